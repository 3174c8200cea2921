"""Built-in scenarios (TOML files beside this module)."""
