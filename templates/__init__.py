"""Package data: `openral_cfg.bundled.templates` (see openral_cfg/bundled/__init__.py)."""
