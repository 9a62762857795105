"""A small on-disk cache of what MuJoCo told us about an MJCF, keyed by content hash.

Importing and running MuJoCo is most of what `lint` and `plan` cost for an unchanged
robot, and its answers (cameras, fovy, joints, bodies, whether robot.yaml's kinematic
tree reproduces the MJCF's body frames) depend only on the file contents. So they are
stored once per content hash and read back without importing MuJoCo.

- Where: ``$OPENRAL_CACHE_DIR`` if set (``off`` turns the cache off), else
  ``$XDG_CACHE_HOME/openral``, else ``~/.cache/openral``.
- Keys: sha256 over a salt (this format's version and MuJoCo's version) and the
  inputs; a key names one JSON file. An entry is never updated in
  place: it is written to a temp file in the same folder and renamed over, so
  concurrent writers each leave a whole file (they write the same bytes) and a reader
  never sees half of one.
- An entry that does not parse, or whose recorded key is not its own, is ignored and
  rebuilt. Any I/O failure makes the cache a miss, never an error: it only saves time.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from functools import cache
from pathlib import Path
from typing import Any

FORMAT_VERSION = 1
ENV_DIR = "OPENRAL_CACHE_DIR"
_OFF = frozenset({"off", "0", "none"})


def cache_dir() -> Path | None:
    """The cache folder, or None when the cache is turned off."""
    explicit = os.environ.get(ENV_DIR)
    if explicit is not None:
        return None if explicit.strip().lower() in _OFF or not explicit.strip() \
            else Path(explicit)
    xdg = os.environ.get("XDG_CACHE_HOME")
    if xdg and Path(xdg).is_absolute():
        return Path(xdg) / "openral"
    try:
        return Path.home() / ".cache" / "openral"
    except RuntimeError:  # no home directory to be found: run uncached
        return None


@cache
def _salt() -> str:
    # MuJoCo's version comes from its dist-info folder's name, found without importing
    # MuJoCo (what the cache exists to avoid) or importlib.metadata (~45 ms here): a new
    # MuJoCo may compile a model differently. Bump FORMAT_VERSION when what is stored
    # (or how it is computed) changes.
    import importlib.util

    version = "?"
    spec = importlib.util.find_spec("mujoco")
    if spec is not None and spec.origin:
        site = Path(spec.origin).resolve().parent.parent
        found = sorted(p.name for p in site.glob("mujoco-*.dist-info"))
        if found:
            version = found[0].removeprefix("mujoco-").removesuffix(".dist-info")
    return f"v{FORMAT_VERSION};mujoco={version}"


def key_of(kind: str, *parts: str) -> str:
    h = hashlib.sha256(f"{_salt()}\0{kind}".encode())
    for part in parts:
        h.update(b"\0")
        h.update(part.encode("utf-8"))
    return h.hexdigest()


def _file(kind: str, key: str) -> Path | None:
    root = cache_dir()
    return None if root is None else root / f"v{FORMAT_VERSION}" / kind / f"{key}.json"


def get(kind: str, key: str) -> dict[str, Any] | None:
    """The stored payload, or None (absent, unreadable, corrupt or someone else's)."""
    path = _file(kind, key)
    if path is None:
        return None
    try:
        entry = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return None
    if not isinstance(entry, dict) or entry.get("key") != key or entry.get("kind") != kind:
        return None
    payload = entry.get("payload")
    return payload if isinstance(payload, dict) else None


def put(kind: str, key: str, payload: dict[str, Any]) -> None:
    """Store ``payload`` (JSON-serialisable) under ``key``; failures are ignored."""
    path = _file(kind, key)
    if path is None:
        return
    data = json.dumps({"kind": kind, "key": key, "payload": payload}, sort_keys=True)
    tmp: str | None = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem[:16]}.",
                                   suffix=".tmp")
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(data)
        os.replace(tmp, path)  # atomic: readers see the old file or the whole new one
        tmp = None
    except OSError:
        pass
    finally:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
