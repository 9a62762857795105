"""`openral lint [PATH ...]`: load, validate and lint robot descriptions.

Exit 0 when no finding is an error, 1 otherwise (including a path that does not exist,
OR110), 2 for usage errors (typer's own). ``--strict`` adds an OR318 error for every
warning, so warnings fail CI without changing what the warning itself says.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from openral_cfg.commands.reporting import REPORTERS, ReportFormat

if TYPE_CHECKING:
    from openral_cfg.diagnostics import Diagnostic

OutputFormat = ReportFormat


def promote_warnings(diagnostics: list[Diagnostic]) -> list[Diagnostic]:
    """One OR318 error beside each warning (--strict)."""
    from openral_cfg.diagnostics import diag

    return [
        diag(
            "OR318",
            f"warning {d.code} is an error under --strict: {d.message}",
            path=d.path,
            line=d.line,
            col=d.col,
        )
        for d in diagnostics
        if d.severity == "warning"
    ]


def summary(files: int, diagnostics: list[Diagnostic]) -> str:
    from openral_cfg.wording import plural

    counts = {s: sum(d.severity == s for d in diagnostics) for s in ("error", "warning", "info")}
    return (
        f"openral lint: {plural(files, 'file')}, {plural(counts['error'], 'error')}, "
        f"{plural(counts['warning'], 'warning')}, {counts['info']} info"
    )


def lint_command(
    paths: Annotated[
        list[Path] | None,
        typer.Argument(
            help="robot.yaml files or directories searched for robot.yaml (default: ./robots "
            "if it exists, else the bundled examples)",
            metavar="PATH",
            show_default=False,
        ),
    ] = None,
    output_format: Annotated[
        OutputFormat, typer.Option("--format", help="text for people, json for tools")
    ] = OutputFormat.text,
    strict: Annotated[bool, typer.Option("--strict", help="warnings fail too")] = False,
) -> None:
    """Check robot descriptions: YAML safety, schema, and semantics against the MJCF."""
    # Imported here, not at module level: `openral --help` should not pay for them.
    from openral_cfg.diagnostics import diag, has_errors
    from openral_cfg.lint.pipeline import ROBOT_FILE, find_robot_files, lint_files
    from openral_cfg.resources import BUNDLED_NOTE, robots_dir

    if paths:
        roots = paths
    else:
        default = robots_dir(None)
        roots = [default.path]
        if default.origin == "bundled" and output_format is OutputFormat.text:
            typer.echo(f"openral lint: {BUNDLED_NOTE}", err=True)
    files = find_robot_files(roots)
    found = [d for per_file in lint_files(files) for d in per_file]
    # A folder with nothing to lint is a mistake (a typo, the wrong checkout), not a pass.
    found += [
        diag("OR110", f"no {ROBOT_FILE} under {root}", path=str(root),
             hint="pass robot folders, robot.yaml files, or a folder that holds them")
        for root in roots
        if root.is_dir() and not any(f.is_file() for f in root.rglob(ROBOT_FILE))
    ]
    if strict:
        found.extend(promote_warnings(found))
    # lint's findings are its output: both formats print them on stdout.
    report = REPORTERS[output_format].render(found, len(files))
    if output_format is OutputFormat.json:
        typer.echo(report)
    else:
        if found:
            typer.echo(report)
        typer.echo(summary(len(files), found))
    raise typer.Exit(1 if has_errors(found) else 0)


def register(app: typer.Typer) -> None:
    app.command("lint", short_help="Check robot.yaml files: YAML, schema, semantics, MJCF.")(
        lint_command)
