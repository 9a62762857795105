"""What every lint rule receives: the description, where its keys are, and its MJCF."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from openral_cfg.description.loader import PathKey, SourceDoc
from openral_cfg.description.mjcf import CompiledMjcf
from openral_cfg.description.models import MjcfFacts, RobotDescription
from openral_cfg.diagnostics import Diagnostic, diag


@dataclass(frozen=True)
class LintInput:
    doc: SourceDoc
    description: RobotDescription
    mjcf: MjcfFacts | None = None
    compiled: CompiledMjcf | None = None

    def report(
        self, code: str, message: str, key: PathKey, hint: str | None = None, **extra: Any
    ) -> Diagnostic:
        """A finding placed at the source position of ``key`` (tuple indices match the
        description's tuples one to one, since validation keeps list order)."""
        return diag(code, message, hint=hint, **self.doc.at(key), **extra)
