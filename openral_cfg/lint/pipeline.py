"""load -> validate -> MJCF facts -> lint, for one file or many; and finding robot files."""

from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from openral_cfg.description.assets import asset_facts
from openral_cfg.description.digest import description_digest
from openral_cfg.description.loader import load
from openral_cfg.description.mjcf import mjcf_facts
from openral_cfg.description.models import MjcfFacts, RobotDescription, SourceFormat
from openral_cfg.description.validate import FORMAT_1, validate
from openral_cfg.diagnostics import Diagnostic
from openral_cfg.lint.context import LintInput
from openral_cfg.lint.rules import lint

ROBOT_FILE = "robot.yaml"


@dataclass(frozen=True)
class LintResult:
    """``description`` is set whenever the file validated, even if lint found errors;
    callers decide with ``diagnostics``."""

    path: str
    description: RobotDescription | None
    mjcf: MjcfFacts | None
    diagnostics: tuple[Diagnostic, ...]
    source_format: SourceFormat = FORMAT_1
    # description/digest.py: what a plan records and the runtime re-checks; "" when the
    # file did not load.
    digest: str = ""


def lint_file(path: Path, robots_dir: Path | None = None) -> LintResult:
    """Every finding for one robot.yaml. ``robots_dir`` anchors ``MjcfFacts.path``
    (default: the robot folder's parent). Never raises on bad input."""
    shown = str(path)
    loaded = load(path, shown)
    found = list(loaded.diagnostics)
    if loaded.doc is None:
        return LintResult(shown, None, None, tuple(found))
    digest = description_digest(loaded.doc)
    checked = validate(loaded.doc)
    found.extend(checked.diagnostics)
    if checked.description is None:
        return LintResult(shown, None, None, tuple(found), checked.source_format, digest)
    facts = mjcf_facts(loaded.doc, robots_dir) if checked.description.sim else None
    if facts is not None:
        found.extend(facts.diagnostics)
    assets = None
    if checked.upstream is not None:
        assets = asset_facts(checked.upstream, loaded.doc)
        found.extend(assets.diagnostics)
    ctx = LintInput(
        checked.view or loaded.doc,
        checked.description,
        facts and facts.facts,
        facts and facts.compiled,
        upstream=checked.upstream,
        source=loaded.doc if checked.upstream is not None else None,
        assets=assets,
    )
    found.extend(lint(ctx))
    ordered = tuple(sorted(found, key=Diagnostic.sort_key))
    return LintResult(shown, checked.description, ctx.mjcf, ordered, checked.source_format,
                      digest)


# Below this many files a worker pool costs more to start than it saves.
PARALLEL_FROM = 32


def lint_files(paths: Sequence[Path]) -> list[tuple[Diagnostic, ...]]:
    """Diagnostics of each file, in input order. Many files are spread over the CPUs:
    parsing YAML is CPU-bound, and forked workers share the parent's imports (MuJoCo's
    included), so a pool of N roughly divides the wall time by N."""
    workers = os.cpu_count() or 1
    if workers <= 1 or len(paths) < PARALLEL_FROM or "fork" not in mp.get_all_start_methods():
        return [lint_file(p).diagnostics for p in paths]
    chunk = max(1, len(paths) // (4 * workers))
    with mp.get_context("fork").Pool(workers) as pool:
        return pool.map(_diagnostics_of, paths, chunksize=chunk)


def _diagnostics_of(path: Path) -> tuple[Diagnostic, ...]:
    return lint_file(path).diagnostics


def find_robot_files(paths: Iterable[Path]) -> list[Path]:
    """A directory is searched recursively for robot.yaml; a file (or a path that does
    not exist, so the loader reports it) is taken as given. Sorted, without repeats."""
    out: list[Path] = []
    for p in paths:
        if p.is_dir():
            out.extend(sorted(p.rglob(ROBOT_FILE)))
        else:
            out.append(p)
    return list(dict.fromkeys(out))
