"""Package data: `openral_cfg.bundled.robots` (see openral_cfg/bundled/__init__.py)."""
