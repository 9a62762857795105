"""Package data: `openral_cfg.bundled.schemas` (see openral_cfg/bundled/__init__.py)."""
