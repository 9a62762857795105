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

from typing import Annotated

import typer

from openral_cfg.commands import bench, examples, keys, lint, node, plan, record, run, schema

app = typer.Typer(
    name="openral",
    help="Lint robot descriptions, compile them into safety-checked plans, render and run them.",
    no_args_is_help=True,
    # --install-completion / --show-completion (bash, zsh, fish, PowerShell).
    add_completion=True,
    pretty_exceptions_enable=False,
    # Plain help: click's layout wraps long option names onto their own line at 80
    # columns, where rich's table cuts them ("--enable-octom…") and adds a type column.
    rich_markup_mode=None,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _version(value: bool) -> None:
    if value:
        from importlib.metadata import version

        typer.echo(f"openral-cfg {version('openral-cfg')}")
        raise typer.Exit()


@app.callback()
def _root(
    _show_version: Annotated[bool, typer.Option(
        "--version", callback=_version, is_eager=True, help="print the version and exit")
    ] = False,
) -> None:
    """Lint robot descriptions, compile them into safety-checked plans, render and run them."""


for _module in (lint, schema, plan, run, node, record, bench, examples, keys):
    _module.register(app)


def main() -> None:
    app()


if __name__ == "__main__":
    main()
