"""Launch files (TOML) and the supervisor that runs one host's share of them."""
