"""Shared test set-up. MUJOCO_GL must be set before anything imports mujoco."""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

REPO_ROOT = Path(__file__).resolve().parent.parent
ROBOTS_DIR = REPO_ROOT / "robots"
SCENES_DIR = REPO_ROOT / "scenes"
