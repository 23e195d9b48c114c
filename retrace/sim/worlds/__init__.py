"""Built-in world files of the simulator (TOML data, shipped as package data)."""
