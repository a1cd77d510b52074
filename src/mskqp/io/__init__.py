"""Bottom layer: files written atomically, the shipped data folders, the version, and the
file formats mskqp reads and writes (OpenSim storage, recorded tables in CSV, OpenSim
ExternalLoads, TOML)."""
