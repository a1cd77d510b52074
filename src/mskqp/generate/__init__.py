"""Generated models: chains of N bodies with k MTUs per joint."""
