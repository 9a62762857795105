"""Package data: `openral_cfg.bundled.scenes` (see openral_cfg/bundled/__init__.py)."""
