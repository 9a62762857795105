"""docs/diagnostics.md documents every code in the table."""

from __future__ import annotations

import re
from pathlib import Path

from openral_cfg.diagnostics import CODES

DOC = Path(__file__).resolve().parent.parent.parent / "docs" / "diagnostics.md"


def test_every_code_is_documented() -> None:
    text = DOC.read_text(encoding="utf-8")
    documented = set(re.findall(r"^### (OR\d{3}) ", text, re.M))
    documented |= set(re.findall(r"^\| (OR\d{3}) \|", text, re.M))
    assert set(CODES) - documented == set()
    assert documented - set(CODES) == set(), "documented codes that do not exist"
