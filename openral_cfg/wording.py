"""Small helpers for what the CLI says: counted nouns and did-you-mean hints.

One place for them so every summary says "1 error" / "2 errors" and every unknown name
gets the same "did you mean 'x'?" wording (difflib, as lint's unknown-key hints do).
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable


def plural(n: int, noun: str, plural_form: str | None = None) -> str:
    """``1 error``, ``0 errors``, ``2 errors`` (``plural_form`` for irregular nouns)."""
    return f"{n} {noun if n == 1 else (plural_form or noun + 's')}"


def closest(word: str, choices: Iterable[str]) -> str | None:
    """The choice ``word`` was most likely meant as, or None (difflib, cutoff 0.6)."""
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return close[0] if close else None


def known_hint(word: str, choices: Iterable[str], listing: str) -> str:
    """``did you mean 'x'? <listing>: a, b, c`` for an unknown name; the listing alone
    when nothing is close, ``<listing>: none`` when there is nothing to list."""
    names = sorted(choices)
    known = f"{listing}: {', '.join(names) or 'none'}"
    match = closest(word, names)
    return f"did you mean '{match}'? {known}" if match else known
