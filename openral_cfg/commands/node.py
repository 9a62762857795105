"""`openral node KIND --plan PLAN.json [--plan-hash HASH] [--domain-id N] [--duration S]`:
one component of a sealed plan as a process on Cyclone DDS (runtime/node.py).

The plan is verified exactly as `openral run` verifies it: its robot description is
found the way `openral plan` finds it (``--robots-dir``, else ``$OPENRAL_ROBOTS_DIR``,
else ``./robots``, else the bundled examples) and the kernel is re-derived from it
(trust.py); where the description is absent only a plan signed by the
``--require-signature`` key (or ``$OPENRAL_REQUIRE_SIGNATURE``) runs. The environment
variables are how a rendered launch file, whose command line is fixed, is pointed at
them. With ``--plan-hash`` a plan whose hash is another is refused (OR543) before
anything starts. This is the command the
rendered launch file runs for each of the project's components, and what
`openral run --transport dds` starts. Exit 0 the run's duration completed, 1 rejected,
3 a fault, 4 the clock stopped (the simulator is gone).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

import typer

from openral_cfg.commands.flags import ScenesDirOpt
from openral_cfg.commands.reporting import ReportFormat, fail

# `openral node` is what a launch file runs, with a command line fixed at render time:
# these two can also come from the environment `ros2 launch` was started in.
NodeRobotsDirOpt = Annotated[Path | None, typer.Option(
    "--robots-dir", metavar="DIR", envvar="OPENRAL_ROBOTS_DIR",
    help="folder of robot folders holding the plan's robot description (default: "
    "./robots if it exists, else the bundled examples)", show_default=False)]
NodeSignatureOpt = Annotated[Path | None, typer.Option(
    "--require-signature", metavar="PUBKEY", envvar="OPENRAL_REQUIRE_SIGNATURE",
    help="run only a plan signed by this ed25519 public key (`openral plan --sign`); "
    "needed where the plan's robot description is not", show_default=False)]


def _default_domain() -> int:
    # ROS 2's convention, so a node started by `ros2 launch` joins the user's domain.
    raw = os.environ.get("ROS_DOMAIN_ID", "0")
    return int(raw) if raw.isdigit() and int(raw) <= 232 else 0


def node_command(
    kind: Annotated[str, typer.Argument(help="the component kind to run (e.g. safety_kernel)",
                                        metavar="KIND")],
    plan_file: Annotated[Path, typer.Option("--plan", help="a plan written by "
                                            "`openral plan --format json`", metavar="FILE")],
    plan_hash: Annotated[str | None, typer.Option(
        "--plan-hash", help="refuse a plan whose hash is not this one", metavar="HASH",
        show_default=False)] = None,
    domain_id: Annotated[int | None, typer.Option(
        "--domain-id", min=0, max=232, metavar="N",
        help="DDS domain (default: $ROS_DOMAIN_ID or 0)",
        show_default=False)] = None,
    duration: Annotated[float | None, typer.Option(
        "--duration", min=0.0, max=3600.0, metavar="SECONDS",
        help="sim seconds to run (default: until stopped, as under ros2 launch)",
        show_default=False)] = None,
    seed: Annotated[int, typer.Option("--seed", min=0, help="random seed", metavar="N")] = 0,
    robots_dir: NodeRobotsDirOpt = None,
    scenes_dir: ScenesDirOpt = None,
    require_signature: NodeSignatureOpt = None,
    result_file: Annotated[Path | None, typer.Option(
        "--result-file", help="write this process's result (JSON) here at exit",
        metavar="FILE",
        show_default=False)] = None,
    ack_timeout: Annotated[float, typer.Option(
        "--ack-timeout", min=0.1, max=600.0, metavar="SECONDS",
        help="wall seconds a silent peer is waited for before it is taken for dead")] = 3.0,
    clock_timeout: Annotated[float, typer.Option(
        "--clock-timeout", min=0.1, max=600.0, metavar="SECONDS",
        help="wall seconds without /clock before this process ends")] = 6.0,
    project_implementations: Annotated[bool, typer.Option(
        "--project-implementations",
        help="run every component with the project's own code, as `openral run` does "
        "(default: components the launch file starts as real ROS 2 packages, e.g. "
        "octomap_server.implementation=ros2, are left to them)")] = False,
    match_timeout: Annotated[float, typer.Option(
        "--match-timeout", min=0.1, max=600.0, metavar="SECONDS",
        help="wall seconds to wait for every subscription to match")] = 60.0,
    end_with_task: Annotated[bool, typer.Option(
        "--end-with-task",
        help="the task controller ends the run once its grab task is done or aborted, as "
        "`openral run --grab` does (default: the stack runs on)")] = False,
) -> None:
    """Run one component of a plan as its own process over Cyclone DDS."""
    from openral_cfg.compiler.verify import load_plan_file
    from openral_cfg.compose import scene_problem
    from openral_cfg.diagnostics import Diagnostic, diag, render_text
    from openral_cfg.resources import robots_dir_for_plan
    from openral_cfg.resources import scenes_dir as default_scenes_dir
    from openral_cfg.transport.node import NodeSettings, run_node

    shown = str(plan_file)
    loaded = load_plan_file(plan_file)
    if isinstance(loaded, Diagnostic):
        raise fail([loaded], ReportFormat.text)
    if plan_hash is not None and plan_hash != loaded.plan_hash:
        raise fail([diag("OR543", f"the plan's hash {loaded.plan_hash[:16]}... is not the "
                         f"expected {plan_hash[:16]}...", path=shown,
                         hint="start every node of a run with the same plan file")],
                   ReportFormat.text)
    resolved = robots_dir_for_plan(robots_dir, loaded.robot.robots_dir_origin).path
    scenes = default_scenes_dir(scenes_dir, resolved)
    missing = scene_problem(loaded.scene, scenes, shown, required=True)
    if missing is not None:
        raise fail([missing], ReportFormat.text)
    settings = NodeSettings(robots_dir=resolved, scenes_dir=scenes,
                            domain_id=_default_domain() if domain_id is None else domain_id,
                            duration_s=duration, seed=seed, result_file=result_file,
                            project_implementations=project_implementations,
                            match_timeout_s=match_timeout, ack_timeout_s=ack_timeout,
                            clock_timeout_s=clock_timeout,
                            require_signature=require_signature,
                            end_with_task=end_with_task)
    code, found = run_node(loaded, kind, settings, shown)
    if found:
        typer.echo(render_text(found), err=True)
    if code:
        raise typer.Exit(code)


def register(app: typer.Typer) -> None:
    app.command("node")(node_command)
