"""One reporter table for every command: how diagnostics are printed in each format.

``text`` is for people: findings go to stderr (so a command's real output on stdout
stays clean to pipe). ``json`` is for tools: one JSON document on stdout and nothing else
there. `lint` prints findings as its output; `plan` and `run` print them beside theirs
(``note``) or instead of it (``fail``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING

import typer

if TYPE_CHECKING:
    from openral_cfg.diagnostics import Diagnostic


class ReportFormat(StrEnum):
    text = "text"
    json = "json"


def _text(found: Sequence[Diagnostic], files: int) -> str:
    from openral_cfg.diagnostics import render_text

    return render_text(found)


def _json(found: Sequence[Diagnostic], files: int) -> str:
    from openral_cfg.diagnostics import render_json

    return render_json(found, files=files)


@dataclass(frozen=True)
class Reporter:
    render: Callable[[Sequence[Diagnostic], int], str]
    to_stderr: bool  # where findings go when they accompany or replace a command's output


REPORTERS: dict[ReportFormat, Reporter] = {
    ReportFormat.text: Reporter(_text, to_stderr=True),
    ReportFormat.json: Reporter(_json, to_stderr=False),
}


def fail(found: Sequence[Diagnostic], fmt: ReportFormat = ReportFormat.text,
         code: int = 1, files: int = 1) -> typer.Exit:
    """Print a rejection in ``fmt``; the caller raises the returned Exit."""
    reporter = REPORTERS[fmt]
    typer.echo(reporter.render(list(found), files), err=reporter.to_stderr)
    return typer.Exit(code)


def note(found: Sequence[Diagnostic], fmt: ReportFormat = ReportFormat.text) -> None:
    """Findings that accompany a successful output (warnings): text only, on stderr, so
    a JSON consumer's stdout holds exactly one document."""
    if found and fmt is ReportFormat.text:
        typer.echo(_text(list(found), 1), err=True)
