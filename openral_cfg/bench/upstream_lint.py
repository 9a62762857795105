"""`openral bench upstream-lint`: whole-process `openral lint` over N upstream-format files.

The files are made in a temp dir from the project's own upstream-format cases
(tests/cases/*/up_*), cycled, each copy made byte-distinct (a trailing comment) so the
parse/validate caches keyed by file hash do not turn 200 files into 23. Every copy keeps
its URDF/SRDF next to it, so the URDF cross-checks run as they would for real files.
Goal: 200 files within 2 s, measured as a subprocess (interpreter start and imports
included), the median of ``--repeats`` runs.
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Annotated

import typer

GOAL_S = 2.0


def make_files(cases: Path, target: Path, count: int) -> list[Path]:
    sources = sorted(p for p in cases.glob("*/up_*") if (p / "robot.yaml").is_file())
    if not sources:
        raise typer.BadParameter(f"no upstream-format cases (*/up_*/robot.yaml) in {cases}",
                                 param_hint="--cases")
    out = []
    for i in range(count):
        src = sources[i % len(sources)]
        folder = target / f"{src.name}_{i:03d}"
        shutil.copytree(src, folder)
        robot = folder / "robot.yaml"
        robot.write_text(robot.read_text(encoding="utf-8") + f"# copy {i}\n", encoding="utf-8")
        out.append(robot)
    return out


def _openral() -> str:
    """The installed `openral` script: the command a user runs, startup included."""
    beside = Path(sys.executable).parent / "openral"
    found = str(beside) if beside.is_file() else shutil.which("openral")
    if found is None:
        raise typer.BadParameter("the openral command is not installed (pip install -e .)")
    return found


def bench(cases: Path, count: int, repeats: int) -> dict[str, object]:
    with tempfile.TemporaryDirectory(prefix="openral-bench-upstream-") as tmp:
        root = Path(tmp)
        make_files(cases, root, count)
        times, cpu = [], []
        exit_codes = set()
        for _ in range(repeats):
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            proc = subprocess.run(
                [_openral(), "lint", str(root), "--format", "json"],
                capture_output=True, text=True, check=False,
                env={**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")},
            )
            times.append(time.perf_counter() - t0)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            # CPU seconds (user + sys, workers included): steadier than wall on a busy box.
            cpu.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
            exit_codes.add(proc.returncode)
            summary = json.loads(proc.stdout)
    return {
        "files": count, "wall_s_median": round(statistics.median(times), 3),
        "wall_s_all": [round(t, 3) for t in times], "goal_s": GOAL_S,
        "cpu_s_median": round(statistics.median(cpu), 3),
        "exit_codes": sorted(exit_codes), "cpus": os.cpu_count(),
        "load_avg_1m": round(os.getloadavg()[0], 2),
        "findings": len(summary.get("diagnostics", [])) if isinstance(summary, dict) else None,
    }


def register(bench_app: typer.Typer) -> None:
    @bench_app.command("upstream-lint")
    def bench_upstream_lint(
        cases: Annotated[Path, typer.Option("--cases", help="folder of */up_* cases")] = Path(
            "tests/cases"),
        count: Annotated[int, typer.Option("--files", min=1, max=5000)] = 200,
        repeats: Annotated[int, typer.Option("--repeats", min=1, max=20)] = 3,
        as_json: Annotated[bool, typer.Option("--json")] = False,
    ) -> None:
        """Whole-process `openral lint` over N upstream-format robot files (goal: 200 in 2 s)."""
        out = bench(cases, count, repeats)
        if as_json:
            typer.echo(json.dumps(out, indent=2, sort_keys=True))
            return
        typer.echo(f"openral lint over {out['files']} upstream-format files: "
                   f"{out['wall_s_median']:.2f} s median of {out['wall_s_all']} "
                   f"(goal <= {GOAL_S} s; cpu {out['cpu_s_median']:.2f} s; {out['cpus']} cpus, "
                   f"load {out['load_avg_1m']})")
