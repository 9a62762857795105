"""`openral bench <what>`: benchmarks. Each lives in openral_cfg/bench/<what>.py and
exposes `register(bench_app)`; this module only groups them."""

from __future__ import annotations

import importlib

import typer

BENCHMARKS = ("sensors", "lift", "kernel", "run")


def register(app: typer.Typer) -> None:
    bench_app = typer.Typer(help="Measure speed and accuracy (figures, not tests).",
                            no_args_is_help=True)
    for name in BENCHMARKS:
        try:
            module = importlib.import_module(f"openral_cfg.bench.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"openral_cfg.bench.{name}":
                raise
            continue  # not written yet
        module.register(bench_app)
    app.add_typer(bench_app, name="bench")
