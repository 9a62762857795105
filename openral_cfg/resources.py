"""The one place that finds the files the package ships and the folders a command uses.

Bundled files (templates, schemas, the example robots and scenes) are reached through
the import system (``openral_cfg.bundled.<kind>``, mapped by setup.py onto the
repository's top-level folders), so an installed wheel and an editable checkout behave
the same and nothing depends on where the source tree is.

Folder defaults, used by every command: ``--robots-dir`` is ``./robots`` when that
exists, otherwise the bundled examples; ``--scenes-dir`` is ``scenes/`` beside the
robots dir, or ``./scenes``, when one exists, otherwise the bundled scenes. Which one was used is
recorded (``RobotsDir.origin``) and goes into the plan as a word, never as a path.
"""

from __future__ import annotations

import importlib.util
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

Kind = Literal["templates", "schemas", "robots", "scenes"]
Origin = Literal["given", "working_dir", "bundled"]

ROBOTS_DIR_NAME = "robots"
SCENES_DIR_NAME = "scenes"
DEFAULT_SCENE = "kitchen"
# What `openral examples copy` writes: the shipped robots and scenes, and the schemas
# their `# yaml-language-server: $schema=../../schemas/...` lines point at (beside robots/).
EXAMPLE_KINDS: tuple[Kind, ...] = ("robots", "scenes", "schemas")
_NOT_DATA = ("__init__.py", "__pycache__", "*.pyc")


def bundled_dir(kind: Kind) -> Path:
    """The folder of a bundled kind, as a real directory (MuJoCo and the runtime open
    files by path, so a zip-only location would not do; wheels install unzipped)."""
    spec = importlib.util.find_spec(f"openral_cfg.bundled.{kind}")
    locations = list(spec.submodule_search_locations or []) if spec is not None else []
    if not locations:  # only a broken installation gets here
        raise RuntimeError(f"the package's bundled {kind} are missing; reinstall openral-cfg")
    return Path(locations[0])


@dataclass(frozen=True)
class RobotsDir:
    path: Path
    origin: Origin

    def describe(self) -> str:
        return {"given": f"{self.path}", "working_dir": f"./{ROBOTS_DIR_NAME}",
                "bundled": "the bundled examples"}[self.origin]


def robots_dir(given: Path | None) -> RobotsDir:
    if given is not None:
        return RobotsDir(given, "given")
    local = Path(ROBOTS_DIR_NAME)
    if local.is_dir():
        return RobotsDir(local, "working_dir")
    return RobotsDir(bundled_dir("robots"), "bundled")


BUNDLED_NOTE = ("no ./robots here; using the bundled example robots "
                "(`openral examples copy DIR` writes them out to edit)")


def robots_dir_for_plan(given: Path | None, origin: Origin) -> RobotsDir:
    """Where to find a plan file's robot: --robots-dir, or the kind of folder the plan
    was compiled from (a plan compiled from the bundled examples runs from them)."""
    if given is not None:
        return RobotsDir(given, "given")
    if origin == "bundled":
        return RobotsDir(bundled_dir("robots"), "bundled")
    return robots_dir(None)


def scenes_dir(given: Path | None, robots: Path) -> Path:
    """--scenes-dir, else scenes/ beside the robots dir, else ./scenes, else the bundled
    scenes (the first that exists)."""
    if given is not None:
        return given
    for candidate in (robots.parent / SCENES_DIR_NAME, Path(SCENES_DIR_NAME)):
        if candidate.is_dir():
            return candidate
    return bundled_dir("scenes")


def copy_examples(dest: Path) -> list[Path]:
    """Copy the bundled robots, scenes and schemas into ``dest/robots``, ``dest/scenes``
    and ``dest/schemas``.

    Refuses (FileExistsError) if any exists: a user's edited robots are never written
    over. Copies into a temporary folder inside ``dest`` first and renames, so a failed
    copy leaves nothing half-written. Returns the folders written."""
    import shutil  # here: shutil and tempfile cost every command ~10 ms to import
    import tempfile

    targets = [dest / kind for kind in EXAMPLE_KINDS]
    existing = [t for t in targets if t.exists()]
    if existing:
        raise FileExistsError(", ".join(str(t) for t in existing))
    dest.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=dest, prefix=".openral-examples."))
    try:
        for kind in EXAMPLE_KINDS:
            shutil.copytree(bundled_dir(kind), staging / kind,
                            ignore=shutil.ignore_patterns(*_NOT_DATA))
        for kind, target in zip(EXAMPLE_KINDS, targets, strict=True):
            os.rename(staging / kind, target)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return targets
