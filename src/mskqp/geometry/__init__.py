"""Bottom-layer geometry: rotation matrices, Euler parameters, cross products."""
