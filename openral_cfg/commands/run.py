"""`openral run` (being written)."""

from __future__ import annotations

import typer


def register(app: typer.Typer) -> None:
    """Register the command on the CLI app (filled in by the owner of this command)."""
