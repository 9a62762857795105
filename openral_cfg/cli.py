"""The `openral` CLI: composes stages and picks a reporter; no logic of its own.

Each command lives in `openral_cfg/commands/<name>.py` and registers itself on `app`.
Building the CLI imports only typer and those thin modules: a command imports the stages
it composes when it runs, so `--help` and `lint` never load MuJoCo or the runtime (a
test checks sys.modules in a subprocess).
Exit codes: 0 ok, 1 findings or rejection, 2 usage, 3 runtime fault (run only).
"""

from __future__ import annotations

import os

# Headless by default: the CLI renders with MuJoCo's EGL backend unless the user chose
# another. This must happen before anything imports mujoco (lint does, for MJCF facts).
os.environ.setdefault("MUJOCO_GL", "egl")

import typer

from openral_cfg.commands import bench, examples, lint, node, plan, run, schema

app = typer.Typer(
    name="openral",
    help="Lint robot descriptions, compile them into safety-checked plans, render and run them.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

for _module in (lint, schema, plan, run, node, bench, examples):
    _module.register(app)


def main() -> None:
    app()


if __name__ == "__main__":
    main()
