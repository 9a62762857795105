"""`openral bench <what>`: benchmarks (figures, not tests). Each lives in
openral_cfg/bench/<what>.py and exposes `register(bench_app)`; this module only groups
them, lazily: a benchmark module imports MuJoCo and the runtime, so it is imported only
when its own command runs (or `openral bench --help` lists them), never to build the CLI.
"""

from __future__ import annotations

import importlib
from typing import Any

import typer
from typer.core import TyperGroup

# command name -> module under openral_cfg.bench (one `register(bench_app)` each)
BENCHES: dict[str, str] = {"sensors": "sensors", "lift": "lift", "kernel": "kernel",
                           "run": "run", "upstream-lint": "upstream_lint", "dds": "dds",
                           "dds-run": "dds_run",
                           "record": "record", "grab": "grab"}


class _LazyBenches(TyperGroup):
    def list_commands(self, ctx: Any) -> list[str]:
        return list(BENCHES)

    def get_command(self, ctx: Any, cmd_name: str) -> Any:
        module_name = BENCHES.get(cmd_name)
        if module_name is None:
            return None
        module = importlib.import_module(f"openral_cfg.bench.{module_name}")
        one = typer.Typer(rich_markup_mode=None)  # plain help, like the root's
        module.register(one)
        # typer vendors its click; go through typer's own builder, not a click import.
        return typer.main.get_group(one).get_command(ctx, cmd_name)


def register(app: typer.Typer) -> None:
    bench_app = typer.Typer(cls=_LazyBenches, no_args_is_help=True,
                            help="Measure speed and accuracy (figures, not tests).")
    app.add_typer(bench_app, name="bench")
