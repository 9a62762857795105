"""Shared test set-up. MUJOCO_GL must be set before anything imports mujoco."""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")
# The MJCF facts cache (openral_cfg/facts_cache.py) never touches the user's own cache
# from a test: one fresh folder per test session, inherited by CLI subprocesses too.
os.environ["OPENRAL_CACHE_DIR"] = tempfile.mkdtemp(prefix="openral-test-cache-")
atexit.register(shutil.rmtree, os.environ["OPENRAL_CACHE_DIR"], ignore_errors=True)

REPO_ROOT = Path(__file__).resolve().parent.parent
ROBOTS_DIR = REPO_ROOT / "robots"
SCENES_DIR = REPO_ROOT / "scenes"

# CI explores the same examples every run (a red CI must be reproducible); local runs keep
# hypothesis' random search so new counterexamples still turn up during development.
import pytest  # noqa: E402
from hypothesis import settings  # noqa: E402

settings.register_profile("ci", derandomize=True, deadline=None, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")


@pytest.fixture
def nothing_built(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """Record any attempt to build the executor or construct a component (a refused or
    rejected plan must start nothing)."""
    from openral_cfg.runtime import component as component_mod
    from openral_cfg.runtime import executor as executor_mod

    calls: list[str] = []

    def no_build(*args: Any, **kwargs: Any) -> Any:
        calls.append("build")
        raise AssertionError("executor.build called for a refused plan")

    def no_init(self: Any, node: Any, ctx: Any) -> None:
        calls.append(node.name)
        raise AssertionError("component constructed for a refused plan")

    monkeypatch.setattr(executor_mod, "build", no_build)
    monkeypatch.setattr(component_mod.Component, "__init__", no_init)
    return calls
