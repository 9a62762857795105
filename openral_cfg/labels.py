"""How a label asked for (`--recall`, `--grab`) matches an object's label: one rule for
recall_object at run time (runtime/recall.py) and the compile-time check that some class
of the detector can match at all (compose.label_problems, OR454).

Case-insensitive, surrounding whitespace ignored: equal is an exact match, the query
inside the label ("mug" in "coffee_mug") a substring match; an empty query matches
nothing.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Literal

MatchKind = Literal["exact", "substring"]


def normalise(text: str) -> str:
    return text.strip().casefold()


def label_match(query: str, label: str) -> MatchKind | None:
    q, name = normalise(query), normalise(label)
    if not q:
        return None
    if name == q:
        return "exact"
    return "substring" if q in name else None


def matching_labels(query: str, labels: Iterable[str]) -> list[str]:
    return sorted(label for label in set(labels) if label_match(query, label) is not None)
