"""`openral keys generate DIR`: an ed25519 key pair for signing plans.

Writes DIR/openral-plan.key (the private key, PEM PKCS#8, mode 0600) and
DIR/openral-plan.pub (the public key, PEM). Existing files are never written over
(exit 1). `openral plan --sign DIR/openral-plan.key` signs a plan;
`openral run|node --require-signature DIR/openral-plan.pub` runs only plans it signed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer


def generate_command(
    dest: Annotated[Path, typer.Argument(
        help="folder to write openral-plan.key and openral-plan.pub into (created if "
        "missing)", metavar="DIR", show_default=False)],
) -> None:
    """Write a new ed25519 key pair for `openral plan --sign` and `--require-signature`."""
    from openral_cfg.compiler.signing import generate_keys

    if dest.exists() and not dest.is_dir():
        raise typer.BadParameter(f"{dest} exists and is not a folder", param_hint="DIR")
    try:
        dest.mkdir(parents=True, exist_ok=True)
        private_path, public_path = generate_keys(dest)
    except FileExistsError as exc:
        typer.echo(f"openral keys: already there: {exc}; nothing written (a key is never "
                   "replaced: pick another DIR or move it away)", err=True)
        raise typer.Exit(1) from None
    except OSError as exc:
        typer.echo(f"openral keys: cannot write keys into {dest}: {exc}", err=True)
        raise typer.Exit(1) from None
    typer.echo(f"wrote {private_path} (private, mode 0600: keep it where plans are compiled)")
    typer.echo(f"wrote {public_path} (public: give it to --require-signature)")


def register(app: typer.Typer) -> None:
    keys_app = typer.Typer(no_args_is_help=True, help="Key pairs for signing plans.")
    keys_app.command("generate", short_help="Write an ed25519 key pair for signing plans.")(
        generate_command)
    app.add_typer(keys_app, name="keys")
