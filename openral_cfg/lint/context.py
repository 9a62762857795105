"""What every lint rule receives: the description, where its keys are, and its MJCF."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from openral_cfg.description.assets import AssetFacts
from openral_cfg.description.loader import PathKey, SourceDoc
from openral_cfg.description.mjcf import CompiledMjcf
from openral_cfg.description.models import MjcfFacts, RobotDescription
from openral_cfg.description.upstream import UpstreamRobot
from openral_cfg.diagnostics import Diagnostic, diag


@dataclass(frozen=True)
class LintInput:
    doc: SourceDoc
    description: RobotDescription
    mjcf: MjcfFacts | None = None
    compiled: CompiledMjcf | None = None
    # Set for an upstream-format file only: its typed model, the file as written (``doc``
    # is the converted view, positioned on the same lines) and its file: assets.
    upstream: UpstreamRobot | None = None
    source: SourceDoc | None = None
    assets: AssetFacts | None = None

    def report(
        self, code: str, message: str, key: PathKey, hint: str | None = None, **extra: Any
    ) -> Diagnostic:
        """A finding placed at the source position of ``key`` (tuple indices match the
        description's tuples one to one, since validation keeps list order)."""
        return diag(code, message, hint=hint, **self.doc.at(key), **extra)

    def report_source(
        self, code: str, message: str, key: PathKey, hint: str | None = None
    ) -> Diagnostic:
        """A finding at ``key`` of the file as written (upstream keys the conversion does
        not carry, such as ``capabilities``)."""
        src = self.source if self.source is not None else self.doc
        return diag(code, message, hint=hint, **src.at(key))

    def source_line(self, key: PathKey) -> int:
        """The line of ``key`` in the file as written (for "see line N" in messages)."""
        src = self.source if self.source is not None else self.doc
        return src.pos(key)[0]
