"""`openral record [--domain-id N] [--topics GLOB]... PATH`: record a running graph on DDS.

What ``ros2 bag record`` does for a graph started by the launch file or by
``openral run --transport dds --domain-id N``: every topic the domain's writers publish
(found by DDS discovery, no plan needed; ``transport/dds_record.py``), written as a
rosbag2 bag (MCAP) into the new folder PATH, until Ctrl-C (SIGINT) or SIGTERM. Then the
bag is finished whole and moved into place; a second Ctrl-C gives up and removes it.

Exit 0 a bag with messages, 1 refused (PATH exists and is not an empty folder, or cannot
be written: OR509, nothing recorded), 2 usage, 3 a runtime fault (the bag removed), 4 the
recording completed but holds no message (the bag is written all the same).
"""

from __future__ import annotations

import signal
import threading
from pathlib import Path
from typing import Annotated, Any

import typer

from openral_cfg.commands.reporting import ReportFormat, fail

EXIT_NOTHING_RECORDED = 4


def _default_domain() -> int:
    from openral_cfg.commands.node import _default_domain as node_default

    return node_default()


def record_command(
    path: Annotated[Path, typer.Argument(
        help="the bag: a new folder (rosbag2 writes metadata.yaml and NAME.mcap in it)",
        metavar="PATH", show_default=False)],
    domain_id: Annotated[int | None, typer.Option(
        "--domain-id", min=0, max=232, metavar="N",
        help="DDS domain of the graph (default: $ROS_DOMAIN_ID or 0)",
        show_default=False)] = None,
    topics: Annotated[list[str] | None, typer.Option(
        "--topics", metavar="GLOB", help="record only topics matching GLOB (repeatable, "
        "fnmatch; default: every topic but the lockstep's acknowledgements)",
        show_default=False)] = None,
) -> None:
    """Record a running graph on DDS into a rosbag2 bag, until Ctrl-C."""
    from openral_cfg.diagnostics import diag, render_text
    from openral_cfg.transport.dds_record import record_graph
    from openral_cfg.wire.record import RecordError

    domain = _default_domain() if domain_id is None else domain_id
    stop = threading.Event()

    def on_signal(signum: int, frame: Any) -> None:
        if stop.is_set():  # the second one: give up, the partial bag goes
            raise KeyboardInterrupt
        stop.set()

    def ready(folder: Any) -> None:
        for removed in folder.leftovers_removed:
            typer.echo(render_text([diag(
                "OR526", f"removed {removed}, a partial bag a killed recording left beside "
                f"{path}", path=str(removed))]), err=True)
        typer.echo(f"openral record: recording DDS domain {domain} into {path} "
                   "(Ctrl-C stops and writes the bag)", err=True)

    def note(text: str) -> None:
        typer.echo(render_text([diag("OR549", text, path=str(path))]), err=True)

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        recording = record_graph(domain, path, tuple(topics or ()), stop.is_set, note, ready)
    except RecordError as exc:
        raise fail([diag("OR509", f"cannot record to {path}: {exc}", path=str(path),
                         hint="give PATH a new folder you can write")],
                   ReportFormat.text) from None
    except KeyboardInterrupt:
        typer.echo("openral record: interrupted again; the partial bag was removed", err=True)
        raise typer.Exit(130) from None
    except Exception as exc:
        raise fail([diag("OR509", f"recording to {path} failed: {type(exc).__name__}: {exc}; "
                         "the partial bag was removed", path=str(path))],
                   ReportFormat.text, code=3) from None
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    total = sum(recording.counts.values())
    typer.echo(f"openral record: wrote {recording.path}: {total} messages on "
               f"{len(recording.counts)} topics, {recording.size_bytes / 1e6:.1f} MB", err=True)
    for topic, n in recording.counts.items():
        typer.echo(f"  {topic}: {n}", err=True)
    if total == 0:
        typer.echo("openral record: nothing recorded (no writer on the domain published "
                   "a selected topic)", err=True)
        raise typer.Exit(EXIT_NOTHING_RECORDED)


def register(app: typer.Typer) -> None:
    app.command("record", short_help="Record a running graph on DDS into a rosbag2 bag.")(
        record_command)
