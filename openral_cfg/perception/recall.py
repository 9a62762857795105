"""recall_object: look an object up in the world state's memory by label.

Ranking: exact label matches (case-insensitive, surrounding whitespace ignored) come
before substring matches ("mug" also finds "coffee_mug", ranked after every "mug");
within a kind, higher confidence first, then the most recently seen, then the lowest
track id, so the order is total and stable. An empty result always carries a reason,
so "nothing found" is never confused with "nothing asked".
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from openral_cfg.contracts.messages import DetectedObject, WorldObjects
from openral_cfg.labels import MatchKind, label_match, normalise

__all__ = ["MatchKind", "RecallMatch", "RecallResult", "recall_object"]


@dataclass(frozen=True)
class RecallMatch:
    label: str
    xyz: tuple[float, float, float]  # map frame
    extent: tuple[float, float, float]
    confidence: float
    last_seen: float
    match: MatchKind
    track_id: int = 0
    frame_id: str = "map"
    observations: int = 0
    # The object's own box from the depth cloud, if world_state has measured it.
    geometry_centre: tuple[float, float, float] | None = None
    geometry_size: tuple[float, float, float] | None = None
    geometry_yaw: float | None = None


@dataclass(frozen=True)
class RecallResult:
    label: str
    found: bool
    matches: tuple[RecallMatch, ...]
    reason: str = ""

    @property
    def best(self) -> RecallMatch | None:
        return self.matches[0] if self.matches else None


def recall_object(objects: Iterable[DetectedObject] | WorldObjects | None,
                  label: str) -> RecallResult:
    """All remembered objects matching ``label``, best first (see module doc)."""
    if isinstance(objects, WorldObjects):
        objects = objects.objects
    pool = tuple(objects or ())
    query = normalise(label)
    if not query:
        return RecallResult(label, False, (), "empty query label")
    if not pool:
        return RecallResult(label, False, (), "the world state holds no objects")
    ranked: list[tuple[int, float, float, int, RecallMatch]] = []
    for obj in pool:
        kind = label_match(label, obj.label)
        if kind is None:
            continue
        m = RecallMatch(obj.label, obj.xyz, obj.extent, obj.confidence, obj.last_seen, kind,
                        obj.track_id, obj.frame_id, obj.observations, obj.geometry_centre,
                        obj.geometry_size, obj.geometry_yaw)
        ranked.append((0 if kind == "exact" else 1, -obj.confidence, -obj.last_seen,
                       obj.track_id, m))
    if not ranked:
        known = ", ".join(sorted({o.label for o in pool}))
        return RecallResult(label, False, (), f"no object labelled like {label!r} "
                            f"(known: {known})")
    ranked.sort(key=lambda r: r[:4])
    return RecallResult(label, True, tuple(r[4] for r in ranked))
