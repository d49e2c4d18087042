"""Package data: the explicit constants (constants.toml) and the AKB link table (links_akb.toml)."""
