"""Many files are linted by a worker pool; the findings must be the sequential ones."""

from __future__ import annotations

from pathlib import Path

from openral_cfg.lint.pipeline import PARALLEL_FROM, lint_file, lint_files

CASES = Path(__file__).resolve().parents[1] / "cases"


def test_pool_gives_the_sequential_findings_in_input_order() -> None:
    paths = sorted(CASES.glob("*/*/robot.yaml"))
    paths = [p for p in paths if p.is_file()]
    assert len(paths) >= PARALLEL_FROM  # the pool is really used
    pooled = lint_files(list(reversed(paths)))
    sequential = [lint_file(p).diagnostics for p in reversed(paths)]
    assert pooled == sequential
    assert sum(len(d) for d in pooled) > len(paths)  # invalid cases carry findings
