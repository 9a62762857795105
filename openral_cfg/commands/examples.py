"""`openral examples copy DIR`: write the bundled example robots and scenes into DIR.

A user who installed the package starts from these: `openral examples copy .` gives
``./robots`` and ``./scenes``, which every command then uses by default, and
``./schemas``, so the files' ``$schema`` lines resolve in an editor. Existing
folders are never written over (exit 1); a failed copy leaves nothing half-written.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer


def copy_command(
    dest: Annotated[Path, typer.Argument(
        help="folder to create robots/, scenes/ and schemas/ in", metavar="DIR",
        show_default=False)],
) -> None:
    """Copy the bundled example robots (panda_mobile, franka_panda), scenes and the
    schemas their $schema lines name to DIR."""
    from openral_cfg.resources import copy_examples

    if dest.exists() and not dest.is_dir():
        raise typer.BadParameter(f"{dest} exists and is not a folder", param_hint="DIR")
    try:
        written = copy_examples(dest)
    except FileExistsError as exc:
        typer.echo(f"openral examples: {exc} already exists; nothing copied "
                   "(pick another DIR or move it away)", err=True)
        raise typer.Exit(1) from None
    except OSError as exc:
        typer.echo(f"openral examples: cannot copy into {dest}: {exc}", err=True)
        raise typer.Exit(1) from None
    for folder in written:
        typer.echo(f"wrote {folder}")


def register(app: typer.Typer) -> None:
    examples_app = typer.Typer(no_args_is_help=True,
                               help="The example robots and scenes shipped with openral.")
    examples_app.command("copy", short_help="Copy the example robots, scenes and schemas to DIR.")(
        copy_command)
    app.add_typer(examples_app, name="examples")
