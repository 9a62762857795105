"""`openral bench <what>`: benchmarks (figures, not tests). Each lives in
openral_cfg/bench/<what>.py and exposes `register(bench_app)`; this module only groups
them."""

from __future__ import annotations

import typer

from openral_cfg.bench import grab, kernel, lift, run, sensors


def register(app: typer.Typer) -> None:
    bench_app = typer.Typer(help="Measure speed and accuracy (figures, not tests).",
                            no_args_is_help=True)
    for module in (sensors, lift, kernel, run, grab):
        module.register(bench_app)
    app.add_typer(bench_app, name="bench")
