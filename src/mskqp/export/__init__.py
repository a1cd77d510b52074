"""Models written for other tools: OpenSim model files."""
