"""The content hash of a robot description: robot.yaml and the MJCF, URDF and SRDF it reads.

A plan records it (``RobotRef.description_hash``) and the runtime recomputes it from the
files it finds before anything starts: a description edited after planning is refused
(OR512) instead of silently disagreeing with the kernel the plan carries.

Each file enters as ``role sha256`` on its own line (the role, not the path, so moving a
robots dir keeps the hash); a ``file:`` asset that cannot be read enters as unreadable, so
its later appearance changes the hash too.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from openral_cfg.description.loader import SourceDoc

DIGEST_VERSION = "openral-description/1"
# The upstream format's assets the validator and lint read (description/assets.py).
_ASSET_KEYS = ("urdf", "mjcf", "srdf")
MAX_ASSET_BYTES = 64 * 1024 * 1024


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _asset_refs(doc: SourceDoc) -> list[tuple[str, str]]:
    assets = doc.data.get("assets")
    if not isinstance(assets, dict):
        return []
    refs = []
    for key in _ASSET_KEYS:
        value = assets.get(key)
        ref = value.get("ref") if isinstance(value, dict) else value
        if isinstance(ref, str) and ref.startswith("file:"):
            refs.append((key, ref[len("file:"):]))
    return refs


def _asset_sha(folder: Path, rel: str) -> str:
    """The same containment rule as the asset reader; anything it would refuse is
    'unreadable' here (lint reports why)."""
    if not rel or rel.startswith(("/", "\\")) or ".." in rel.replace("\\", "/").split("/"):
        return "unreadable"
    base, target = folder.resolve(), (folder / rel).resolve()
    try:
        if not target.is_relative_to(base) or not target.is_file() \
                or target.stat().st_size > MAX_ASSET_BYTES:
            return "unreadable"
        return _sha(target.read_bytes())
    except OSError:
        return "unreadable"


def description_digest(doc: SourceDoc) -> str:
    """sha256 over the robot.yaml bytes, the MJCF text (format 1's sim.mjcf) and every
    ``file:`` asset (the upstream format's urdf, mjcf, srdf)."""
    lines = [DIGEST_VERSION, f"robot.yaml {doc.sha256}"]
    if doc.mjcf_text is not None:
        lines.append(f"sim.mjcf {_sha(doc.mjcf_text.encode('utf-8'))}")
    for key, rel in _asset_refs(doc):
        lines.append(f"assets.{key} {_asset_sha(doc.path.parent, rel)}")
    return _sha(("\n".join(lines) + "\n").encode("utf-8"))
