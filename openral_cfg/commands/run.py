"""`openral run [PLAN_FILE] --robot NAME ...`: run a plan's components on MuJoCo.

Either a plan file (validated OR503, hash OR501, its robot description's hash OR531 or
signature OR533/OR534, posture OR502, re-derived from the description OR530: trust.py;
nothing starts on failure) or ``--robot`` (compiled exactly as `openral plan` does:
compose.compile_robot). Exit 0 the run completed (an E-stop is an outcome), 1 rejected, 2 usage,
3 runtime fault, 143 terminated by SIGTERM (a clean abnormal end: nothing left behind).
``--format json`` puts the report, and nothing else, on stdout.
"""

from __future__ import annotations

import sys
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any

import typer

from openral_cfg.commands.flags import (
    DetectorOpt,
    GrabOpt,
    KernelCheckOpt,
    LatencyOpt,
    LaunchFlags,
    OctomapOpt,
    PipelineOpt,
    RequireSignatureOpt,
    RobotsDirOpt,
    SceneOpt,
    ScenesDirOpt,
    SetOpt,
    StartOpt,
    check_names,
    complete_robot,
    pipeline_options,
)
from openral_cfg.commands.reporting import ReportFormat, fail, note
from openral_cfg.runner.terminate import EXIT_TERMINATED, Terminated, sigterm_raises

# Completed but not done: the run ended normally, and what it was asked to do did not
# happen (E-stop, failed grab, nothing recalled). README and docs/report.md list the codes.
EXIT_NOT_DONE = 4

# The run's own output formats are the reporter table's.
RunFormat = ReportFormat

GRAB_MAX_DURATION_S = 60.0  # --grab stops when the task ends; this bounds a stuck task


class Transport(StrEnum):
    inprocess = "inprocess"  # one process, the in-process bus (deterministic; default)
    dds = "dds"  # one process per component over Cyclone DDS (runtime/dds_run.py)


class _Progress:
    """A one-line progress display on stderr, only when stderr is a terminal: a bar over
    the run's duration, or, for a grab (whose duration is only a bound), the sim time and
    what the task is doing (``status``, called by the runner when that changes)."""

    WIDTH = 79

    def __init__(self, duration_s: float, grab: bool = False) -> None:
        self.duration = max(duration_s, 1e-9)
        self.grab = grab
        self.last = -1
        self.words = ""
        self.t = 0.0

    def __call__(self, t: float) -> None:
        self.t = t
        if self.grab:
            tenth = int(t * 10)
            if tenth != self.last:
                self.last = tenth
                self._line(f"{t:6.1f} s sim  {self.words}")
            return
        filled = int(30 * min(t / self.duration, 1.0))
        if filled != self.last:
            self.last = filled
            self._line(f"[{'#' * filled}{' ' * (30 - filled)}] "
                       f"{t:5.2f}/{self.duration:.2f} s sim")

    def status(self, words: str) -> None:
        self.words = words
        self._line(f"{self.t:6.1f} s sim  {words}")

    def _line(self, text: str) -> None:
        text = text if len(text) <= self.WIDTH else text[:self.WIDTH - 1] + "…"
        sys.stderr.write(f"\r{text:<{self.WIDTH}}")
        sys.stderr.flush()

    def done(self) -> None:
        sys.stderr.write("\n")
        sys.stderr.flush()


def run_command(
    plan_file: Annotated[Path | None, typer.Argument(
        help="a plan written by `openral plan --format json`", metavar="PLAN_FILE",
        show_default=False)] = None,
    robot: Annotated[str | None, typer.Option(
        "--robot", help="compile this robot (NAME in --robots-dir, or a robot.yaml PATH) "
        "and run it", metavar="NAME|PATH", autocompletion=complete_robot,
        show_default=False)] = None,
    robots_dir: RobotsDirOpt = None,
    scenes_dir: ScenesDirOpt = None,
    enable_octomap: OctomapOpt = None,
    enable_octomap_kernel_check: KernelCheckOpt = None,
    enable_object_detector: DetectorOpt = None,
    sets: SetOpt = None,
    scene: SceneOpt = None,
    # Run-only options below (declared here, beside the shared launch flags).
    duration: Annotated[float | None, typer.Option(
        "--duration", min=0.0, max=3600.0, metavar="SECONDS",
        help="sim seconds to run [default: 4, or up to 60 with --grab]",
        show_default=False)] = None,
    recall: Annotated[str | None, typer.Option(
        "--recall", help="recall_object(LABEL) at the end of the run", metavar="LABEL",
        show_default=False)] = None,
    seed: Annotated[int, typer.Option("--seed", min=0, help="random seed", metavar="N")] = 0,
    # -- the grab (issue 12): compiled into the plan like the other plan flags ----------
    grab: GrabOpt = None,
    start: StartOpt = None,
    pipeline: PipelineOpt = None,
    perception_latency: LatencyOpt = None,
    out: Annotated[Path | None, typer.Option(
        "--out", help="write plan.json, report.json and detection.png here (an earlier "
        "run's are removed first)", metavar="DIR",
        show_default=False)] = None,
    output_format: Annotated[RunFormat, typer.Option(
        "--format", help="text for people; json: the report, and nothing else, on stdout")
    ] = RunFormat.text,
    # --- recording (issue 11; DDS: issue 20): options only; the recorders are
    # wire/record.py (in-process) and transport/dds_record.py (--transport dds) ---------
    record: Annotated[Path | None, typer.Option(
        "--record", help="write a rosbag2 bag (MCAP) of the run to this new folder",
        metavar="DIR",
        show_default=False)] = None,
    record_topics: Annotated[list[str] | None, typer.Option(
        "--record-topics", help="record only plan topics matching GLOB (repeatable; "
        "default: every topic)", metavar="GLOB", show_default=False)] = None,
    # --- transport (issue 13): the runtime is runtime/dds_run.py ----------------------
    transport: Annotated[Transport, typer.Option(
        "--transport", help="inprocess: one process; dds: one process per component over "
        "Cyclone DDS (loopback unless CYCLONEDDS_URI is set)")] = Transport.inprocess,
    domain_id: Annotated[int | None, typer.Option(
        "--domain-id", min=0, max=232, metavar="N", help="DDS domain of a --transport dds run "
        "(default: a free one)", show_default=False)] = None,
    require_signature: RequireSignatureOpt = None,
    # --- live view (issue 21): the server is live/foxglove.py -------------------------
    foxglove: Annotated[str | None, typer.Option(
        "--foxglove", metavar="[HOST:]PORT", help="stream the run live to Foxglove on this "
        "WebSocket address (HOST defaults to 127.0.0.1; docs/foxglove.md)",
        show_default=False)] = None,
) -> None:
    """Run a plan's component graph in-process on MuJoCo and report what happened."""
    # Imported here: MuJoCo and the components load only when something runs.
    from openral_cfg.compiler.verify import load_plan_file
    from openral_cfg.compose import compile_robot, recall_problems, scene_problem
    from openral_cfg.diagnostics import Diagnostic, diag
    from openral_cfg.resources import BUNDLED_NOTE, robots_dir_for_plan
    from openral_cfg.resources import scenes_dir as default_scenes_dir

    flags = LaunchFlags.of(enable_octomap, enable_octomap_kernel_check,
                           enable_object_detector, sets, scene)
    if (plan_file is None) == (robot is None):
        raise typer.BadParameter("give either PLAN_FILE or --robot NAME (exactly one)")
    if plan_file is not None and (flags.any_typed or grab is not None or start is not None
                                  or pipeline is not None or perception_latency is not None):
        raise typer.BadParameter("plan flags (--enable-*, --set, --scene, --grab, --start, "
                                 "--pipeline, --perception-latency) only "
                                 "apply with "
                                 "--robot; a plan file is run as compiled")
    live = _live_address(foxglove, transport)
    if out is not None:
        from openral_cfg.runner.outputs import out_problem

        # Before anything is compiled or run: found after the run, the run would be lost.
        problem = out_problem(out)
        if problem is not None:
            raise fail([diag("OR525", problem, path=str(out),
                             hint="give --out a folder you can write (it is made if new)")],
                       output_format)

    check_names(grab=grab, start=start)
    if robot is not None:
        options = flags.options(grab=grab, start=start,
                                **pipeline_options(pipeline, perception_latency))
        compiled = compile_robot(robot, robots_dir, options, scene_given=flags.scene_given,
                                 scenes_dir=scenes_dir, require_scene=True)
        plan, shown, resolved_dir = compiled.plan, robot, compiled.robots_dir
        if plan is None:
            raise fail(compiled.diagnostics, output_format)
        note(compiled.diagnostics, output_format)
        if compiled.origin == "bundled" and output_format is RunFormat.text:
            typer.echo(f"openral run: {BUNDLED_NOTE}", err=True)
        resolved_scenes = compiled.scenes_dir or default_scenes_dir(scenes_dir, resolved_dir)
    else:
        assert plan_file is not None
        loaded = load_plan_file(plan_file)
        if isinstance(loaded, Diagnostic):
            raise fail([loaded], output_format)
        plan, shown = loaded, str(plan_file)
        resolved_dir = robots_dir_for_plan(robots_dir, plan.robot.robots_dir_origin).path
        resolved_scenes = default_scenes_dir(scenes_dir, resolved_dir)
        missing = scene_problem(plan.scene, resolved_scenes, shown, required=True)
        if missing is not None:
            raise fail([missing], output_format)

    if recall is not None:
        # Refused before anything starts: a recall that cannot find anything would only
        # say so after the whole run (OR453, OR454).
        problems = recall_problems(recall, plan.options.enable_object_detector, plan.scene,
                                   resolved_scenes, plan.robot.description_path
                                   if robot is not None else shown)
        if problems:
            raise fail(problems, output_format)

    # A plan compiled with --grab (from the flag, or in a plan file) grabs its label, which
    # implies recalling it, and runs until the task ends (bounded).
    if plan.options.grab is not None and recall is None:
        recall = plan.options.grab
    if duration is None:
        duration = GRAB_MAX_DURATION_S if plan.options.grab is not None else 4.0

    if transport is Transport.dds:
        # --grab over DDS: the task controller is its own process; the referee runs in
        # the simulator's process, on its MuJoCo, and the run ends when the task has
        # (runner/dds_run.py, transport/node.py).
        from openral_cfg.runner.dds_run import DdsRunSettings, run_dds
        from openral_cfg.runner.inprocess import RunOutcome

        _fresh_out(out, output_format)
        try:
            with sigterm_raises():
                dds = run_dds(plan, DdsRunSettings(robots_dir=resolved_dir,
                                                   scenes_dir=resolved_scenes,
                                                   duration_s=duration, seed=seed,
                                                   recall=recall, domain_id=domain_id,
                                                   require_signature=require_signature,
                                                   record=record,
                                                   record_topics=tuple(record_topics or ())),
                              shown=shown)
        except Terminated:
            typer.echo("openral run: terminated (SIGTERM); every process of the run was "
                       "stopped" + ("; its partial bag was removed" if record is not None
                                    else ""), err=True)
            raise typer.Exit(EXIT_TERMINATED) from None
        except KeyboardInterrupt:
            # run_dds has stopped every process it started (by pid) before this point,
            # the recorder's too (its partial bag removed).
            typer.echo("openral run: interrupted; every process of the run was stopped"
                       + ("; its partial bag was removed" if record is not None else ""),
                       err=True)
            raise typer.Exit(130) from None
        outcome = RunOutcome(exit_code=dds.exit_code, report=dds.report,
                             diagnostics=list(dds.diagnostics or []),
                             grab_image=dds.grab_image)
    else:
        if domain_id is not None:
            raise typer.BadParameter("--domain-id applies to --transport dds only",
                                     param_hint="--domain-id")
        _fresh_out(out, output_format)
        try:
            with sigterm_raises():
                outcome = _run_inprocess(plan, shown, resolved_dir, resolved_scenes, duration,
                                         seed, recall, record, record_topics, output_format,
                                         require_signature, live)
        except Terminated:
            # run_plan's cleanup has run on the way out: the recorder aborted (its partial
            # bag removed, its process ended) and the executor closed.
            typer.echo("openral run: terminated (SIGTERM); the run was stopped"
                       + ("; its partial bag was removed" if record is not None else ""),
                       err=True)
            raise typer.Exit(EXIT_TERMINATED) from None
    _finish(outcome, plan, out, output_format)


def _fresh_out(out: Path | None, output_format: RunFormat) -> None:
    """--out holds one run's set: the earlier run's files go before this run starts."""
    if out is None:
        return
    from openral_cfg.runner.outputs import clear_outputs

    removed = clear_outputs(out) if out.is_dir() else []
    if removed and output_format is RunFormat.text:
        typer.echo(f"openral run: removed {', '.join(removed)} of an earlier run from {out} "
                   "(--out holds this run's files only)", err=True)


def _live_address(value: str | None, transport: Transport) -> tuple[str, int] | None:
    """--foxglove [HOST:]PORT, checked before anything is compiled (usage error, 2)."""
    if value is None:
        return None
    from openral_cfg.live.address import AddressError, parse_address

    if transport is Transport.dds:
        raise typer.BadParameter("--foxglove streams in-process runs; with --transport dds "
                                 "run foxglove_bridge on the run's domain", param_hint="--foxglove")
    try:
        host, port = parse_address(value)
    except AddressError as exc:
        raise typer.BadParameter(str(exc), param_hint="--foxglove") from None
    return host, port


def _announce(host: str, port: int) -> None:
    from openral_cfg.live.address import is_loopback, url

    typer.echo(f"openral run: live view on {url(host, port)} (Foxglove: Open connection > "
               "Foxglove WebSocket; docs/foxglove.md)", err=True)
    if not is_loopback(host):
        typer.echo(f"openral run: warning: {host} is not loopback; anyone who can reach "
                   f"port {port} there can watch this run (no authentication, no TLS)",
                   err=True)


def _run_inprocess(plan: Any, shown: str, resolved_dir: Path, resolved_scenes: Path,
                   duration: float, seed: int, recall: str | None, record: Path | None,
                   record_topics: list[str] | None, output_format: RunFormat,
                   require_signature: Path | None = None,
                   live: tuple[str, int] | None = None) -> Any:
    from openral_cfg.runner.inprocess import RunSettings, run_plan

    settings = RunSettings(robots_dir=resolved_dir, scenes_dir=resolved_scenes,
                           duration_s=duration, seed=seed, recall=recall,
                           record=record, record_topics=tuple(record_topics or ()),
                           require_signature=require_signature, foxglove=live)
    if live is not None:
        _announce(*live)
    progress = (_Progress(duration, grab=plan.options.grab is not None)
                if output_format is RunFormat.text and sys.stderr.isatty() else None)
    try:
        outcome = run_plan(plan, settings, progress, shown=shown)
    finally:
        if progress is not None:
            progress.done()
    if outcome.live_summary is not None:
        typer.echo(f"openral run: {outcome.live_summary}", err=True)
    return outcome


def _finish(outcome: Any, plan: Any, out: Path | None, output_format: RunFormat) -> None:
    from openral_cfg.contracts.report import render_text as report_text
    from openral_cfg.diagnostics import render_text
    from openral_cfg.runner.outputs import report_to_json, write_outputs
    from openral_cfg.runner.report import unmet_goal

    if outcome.report is None:
        raise fail(outcome.diagnostics, output_format, outcome.exit_code)
    if output_format is RunFormat.json:
        typer.echo(report_to_json(outcome.report), nl=False)
    else:
        typer.echo(report_text(outcome.report))
    if outcome.diagnostics:
        typer.echo(render_text(outcome.diagnostics), err=True)
    if out is not None:
        try:
            write_outputs(out, plan, outcome)
        except OSError as exc:
            typer.echo(f"error: cannot write outputs to {out}: {exc}", err=True)
            raise typer.Exit(outcome.exit_code or 1) from None
    if outcome.exit_code:
        raise typer.Exit(outcome.exit_code)
    # Completed but not done (the kernel E-stopped, the grab failed, the recall found
    # nothing): one sentence of cause, once, and exit 4. 0 only when every goal was met.
    cause = unmet_goal(outcome.report)
    if cause is not None:
        typer.echo(f"openral run: not done: {cause}", err=True)
        raise typer.Exit(EXIT_NOT_DONE)


def register(app: typer.Typer) -> None:
    app.command("run", short_help="Run a plan on MuJoCo and report what happened.")(
        run_command)
