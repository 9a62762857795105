"""The run stage: RuntimePlan -> RunReport (+ the artefacts written by ``--out``).

Order matters and is the safety argument: the plan is verified (content hash, OR501;
kernel posture and wiring against the baseline, OR502) before any component is
constructed, so a tampered or weakened plan starts nothing. Only then are the components
built (executor.build) and stepped; the safety kernel re-checks its posture in start().

Exit codes carried in ``RunOutcome.exit_code``: 0 the run completed (an E-stop is an
outcome, not a failure), 1 the plan was rejected, 3 a runtime fault (a component raised,
or the world could not be built).
"""

from __future__ import annotations

import io
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from openral_cfg.atomic import write_bytes_atomically
from openral_cfg.compiler.graph import check_graph, node_topics, topic_table
from openral_cfg.compiler.params import (
    MujocoSimParams,
    Params,
    SafetyKernelParams,
    TaskControllerParams,
    WorldStateParams,
)
from openral_cfg.compiler.plan import ComponentNode, RuntimePlan, content_hash, plan_to_json
from openral_cfg.compiler.posture import decide_posture, hand_links
from openral_cfg.description.models import has_capsules
from openral_cfg.diagnostics import Diagnostic, diag
from openral_cfg.kinds import PARAMS_BY_KIND
from openral_cfg.runtime import executor as executor_mod
from openral_cfg.runtime.bus import Bus
from openral_cfg.runtime.component import RuntimeContext
from openral_cfg.runtime.components.safety_kernel import (
    RUNTIME_FLOOR,
    KernelRefused,
    posture_problems,
)
from openral_cfg.runtime.messages import DetectedObject, Image, KernelStatus, WorldObjects
from openral_cfg.runtime.ports import PortError
from openral_cfg.runtime.report import (
    ComponentTiming,
    DetectedObjectReport,
    EStop,
    FaultReport,
    GroundTruthObject,
    KernelReport,
    RecallMatch,
    RecallReport,
    RecordingReport,
    RunReport,
    TimingReport,
)
from openral_cfg.runtime.verification import PlanVerification, issue

MAX_PLAN_BYTES = 8 * 1024 * 1024
OnTick = Callable[[float], bool | None]


@dataclass(frozen=True)
class RunSettings:
    robots_dir: Path
    scenes_dir: Path
    duration_s: float = 4.0
    seed: int = 0
    recall: str | None = None
    record: Path | None = None  # write a rosbag2 bag (MCAP) here
    record_topics: tuple[str, ...] = ()  # globs over the plan's topics; () = all
    foxglove: tuple[str, int] | None = None  # (host, port): live view (live/foxglove.py)


@dataclass
class RunOutcome:
    exit_code: int
    report: RunReport | None = None
    diagnostics: list[Diagnostic] = field(default_factory=list)
    # For the overlay: the detection camera's last image and what was drawn on it.
    detection_image: Image | None = None
    detections: Any = None  # runtime.messages.Detections | None
    image_from_map: np.ndarray | None = None  # T_optical_from_map at the image stamp
    grab_image: np.ndarray | None = None  # --grab: the object and hand at the end (MuJoCo)
    live_summary: str | None = None  # --foxglove: what the live view sent (not the report)


# -- verification (before anything is built) ----------------------------------------------

def load_plan_file(path: Path) -> RuntimePlan | Diagnostic:
    """Parse a plan file; every failure is an OR503 diagnostic, never an exception."""
    shown = str(path)
    try:
        if not path.is_file():  # a FIFO or device would block or never end
            return diag("OR503", "the plan is not a regular file", path=shown,
                        hint="pass a file written by `openral plan --format json`")
        if path.stat().st_size > MAX_PLAN_BYTES:
            return diag("OR503", f"plan file exceeds {MAX_PLAN_BYTES} bytes", path=shown)
        text = path.read_text(encoding="utf-8")
        data = json.loads(text)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        return diag("OR503", f"cannot read the plan: {exc}", path=shown,
                    hint="pass a file written by `openral plan --format json`")
    try:
        return RuntimePlan.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or "(top level)"
        return diag("OR503", f"not a valid RuntimePlan: {where}: {first['msg']} "
                    f"({exc.error_count()} error(s))", path=shown,
                    hint="regenerate it with `openral plan --format json`")


def verify_plan(plan: RuntimePlan, shown: str = "<plan>") -> list[Diagnostic]:
    """OR501 (hash) and OR502 (kernel weaker than baseline or bypassable)."""
    found: list[Diagnostic] = []
    actual = content_hash(plan)
    if actual != plan.plan_hash:
        found.append(diag("OR501", f"plan_hash {plan.plan_hash[:16] or '(empty)'}... does not "
                          f"match the content ({actual[:16]}...): the plan was edited after "
                          "compile", path=shown, hint="recompile with `openral plan`"))
    for problem in kernel_wiring_problems(plan):
        found.append(diag("OR502", problem, path=shown,
                          hint="the baseline is {envelope, self_collision}; recompile the plan"))
    if not found:
        derived, _ = topic_table(plan.components, shown)
        if derived != plan.topics:
            found.append(diag("OR508", "the plan's topic table differs from the one its "
                              "components' params give", path=shown,
                              hint="recompile the plan with `openral plan`"))
    return found


def verify(plan: RuntimePlan, shown: str = "<plan>") -> PlanVerification | list[Diagnostic]:
    """``verify_plan``, and on success the token the safety kernel needs to start."""
    rejected = verify_plan(plan, shown)
    return rejected if rejected else issue(plan.plan_hash)


def kernel_wiring_problems(plan: RuntimePlan) -> list[str]:
    """The kernel exists, its posture is the plan's, the one the options decide, and not
    below baseline, and it is the only way a command reaches the simulator.

    Wiring is re-derived from each node's typed params (what the component will really
    subscribe to and publish), never taken from the node's declared topic lists, and the
    compiler's graph checks run again on it: one publisher per topic means nothing but
    the kernel can feed the simulator's command topic."""
    problems: list[str] = []
    typed: list[tuple[ComponentNode, Params]] = []
    for node in plan.components:
        try:
            params = PARAMS_BY_KIND[node.kind].model_validate(node.params)
        except ValidationError as exc:
            return [f"{node.name} params invalid: {exc.errors()[0]['msg']}"]
        pubs, subs = node_topics(params)
        if pubs != node.publishes or subs != node.subscribes:
            problems.append(f"{node.name}'s declared topics differ from its params")
        typed.append((node.model_copy(update={"publishes": pubs, "subscribes": subs}), params))
    problems += [d.message for d in check_graph([n for n, _ in typed], plan.external_topics,
                                                "<plan>") if d.is_error]
    kernels = [p for n, p in typed if isinstance(p, SafetyKernelParams)]
    if len(kernels) != 1:
        return [*problems, f"the plan has {len(kernels)} safety_kernel components "
                "(exactly 1 required)"]
    kernel = kernels[0]
    problems += posture_problems(kernel)
    if kernel.posture != plan.kernel:
        problems.append("the safety_kernel's posture differs from the plan's kernel posture")
    decided = decide_posture(plan.options.enable_octomap, plan.options.enable_octomap_kernel_check,
                             has_capsules(kernel.collision_geometry), RUNTIME_FLOOR,
                             grasp_requested=plan.options.grab is not None,
                             grasp_links=hand_links(kernel.joints))
    if (decided.checks, decided.world_voxel_enabled) != (kernel.posture.checks,
                                                         kernel.posture.world_voxel_enabled):
        problems.append(f"the kernel runs {list(kernel.posture.checks)} but the plan's options "
                        f"decide {list(decided.checks)}")
    if (decided.grasp_exclusion, decided.grasp_links, decided.grasp_lift_allowance_m) != (
            kernel.posture.grasp_exclusion, kernel.posture.grasp_links,
            kernel.posture.grasp_lift_allowance_m):
        problems.append("the kernel's grasp exclusion differs from the one the plan's options "
                        f"decide ({list(decided.grasp_links)} excluded links)")
    for node, params in typed:
        if isinstance(params, MujocoSimParams):
            if params.command_topic != kernel.command_out_topic:
                problems.append(f"{node.name} does not read the kernel's output topic")
            # One forwarded target per simulator step at most: a slower kernel would let
            # each target jump further than the speed limit allows per step.
            if kernel.rate_hz < params.rate_hz:
                problems.append(f"the kernel runs at {kernel.rate_hz} Hz, slower than "
                                f"{node.name} ({params.rate_hz} Hz)")
        if isinstance(params, TaskControllerParams) and \
                params.command_topic != kernel.command_in_topic:
            problems.append(f"{node.name} does not send its commands to the kernel")
    return problems


def simulator_missing(plan: RuntimePlan, shown: str = "<plan>") -> Diagnostic | None:
    """OR520: `openral run` runs plans on MuJoCo. A hardware plan (no mujoco_sim; every
    upstream-format robot, whose MJCF is a package reference) would start its kernel and
    perception against an empty world and report nothing true: refuse it instead."""
    if plan.component("mujoco_sim") is not None:
        return None
    return diag(
        "OR520",
        f"plan for robot '{plan.robot.name}' ({plan.robot.source_format}) has no simulator: "
        "`openral run` runs plans on MuJoCo, and this one targets hardware",
        path=shown,
        hint="render it for the robot instead (`openral plan --format launch`), or give the "
        "robot a format-1 sim: block with its MJCF",
    )


# -- running ----------------------------------------------------------------------------

def run_plan(plan: RuntimePlan, settings: RunSettings, on_tick: OnTick | None = None,
             shown: str = "<plan>") -> RunOutcome:
    token = verify(plan, shown)
    if not isinstance(token, PlanVerification):
        return RunOutcome(exit_code=1, diagnostics=token)
    no_sim = simulator_missing(plan, shown)
    if no_sim is not None:
        return RunOutcome(exit_code=1, diagnostics=[no_sim])
    bus = Bus()
    recorder = None
    clock: list[Any] = [lambda: 0.0]  # the executor's clock, once it exists
    if settings.record is not None:
        # Imported only to record: rosbags and the message definitions load here.
        from openral_cfg.runtime.record import Recorder, RecordError, select_topics

        try:
            recorder = Recorder(plan, settings.record,
                                select_topics(plan, settings.record_topics),
                                lambda: clock[0]())
        except (RecordError, OSError) as exc:
            return RunOutcome(exit_code=1, diagnostics=[diag(
                "OR509", f"cannot record to {settings.record}: {exc}", path=shown,
                hint="give --record a new folder (rosbag2 writes metadata.yaml and one .mcap)")])
        bus.add_tap(recorder)
    # After the recorder: its process is forked before the live view starts threads.
    live = _start_live(plan, settings, lambda: clock[0](), shown)
    if isinstance(live, Diagnostic):
        if recorder is not None:
            recorder.abort()
        return RunOutcome(exit_code=1, diagnostics=[live])
    if live is not None:
        bus.add_tap(live)
    ctx = RuntimeContext(bus=bus, seed=settings.seed, robots_dir=settings.robots_dir,
                         scenes_dir=settings.scenes_dir, plan_hash=plan.plan_hash,
                         verification=token)
    taps = _TopicWatch(plan)
    bus.add_tap(taps)
    t_build = time.perf_counter()
    try:
        ex = executor_mod.build(plan, ctx)
    except executor_mod.BuildError as exc:
        if recorder is not None:
            recorder.abort()
        if live is not None:
            live.close()
        code = exc.code or ("OR505" if "MuJoCo" in str(exc) or "MJCF" in str(exc) else "OR504")
        # A port violation is the plan's wiring refused (1); anything else a fault (3).
        return RunOutcome(exit_code=1 if exc.code else 3,
                          diagnostics=[diag(code, str(exc), path=shown)])
    with ex:
        # start() (renderer contexts, initial poses) counts as setup, not as stepping:
        # the RTF is about the steady state. A start fault is returned by run() below.
        clock[0] = lambda: ex.now
        started = ex.start()
        build_s = time.perf_counter() - t_build
        monitor, watched = _grab_watch(plan, ctx, ex, on_tick)
        ticked = watched
        hooks = [h.tick for h in (recorder, live) if h is not None]
        if hooks:
            def ticked(t: float) -> bool | None:
                for hook in hooks:
                    hook(t)
                return watched(t) if watched is not None else None

        t0 = time.perf_counter()
        try:
            # A start fault has closed the executor already: report it, step nothing.
            result = ex.run(settings.duration_s, ticked) if started is None else \
                executor_mod.RunResult(ticks=0, sim_time=0.0, fault=started,
                                       timings=dict(ex.timings))
        except BaseException:
            if recorder is not None:
                recorder.abort()
            if live is not None:
                live.close()
            raise
        wall = time.perf_counter() - t0
        outcome = _collect(plan, settings, ctx, ex, result, wall, build_s, taps)
        if monitor is not None and outcome.report is not None:
            outcome.report = outcome.report.model_copy(
                update={"grab": _grab_report(plan, ex, monitor)})
            outcome.grab_image = monitor.snapshot()
    if live is not None:
        outcome.live_summary = live.close().summary()
    if recorder is not None and outcome.report is not None:
        # A bag of a run that faulted is kept (it is complete up to the fault).
        try:
            recording = recorder.close()
        except (OSError, RuntimeError) as exc:  # RecordError is a RuntimeError
            recorder.abort()
            outcome.exit_code = outcome.exit_code or 1
            outcome.diagnostics.append(diag("OR509", f"cannot finish the bag: {exc}",
                                            path=shown))
        else:
            outcome.report = outcome.report.model_copy(update={"recording": RecordingReport(
                path=str(recording.path), size_bytes=recording.size_bytes,
                messages=recording.counts, types=recording.types)})
    fault = result.fault
    if fault is not None and isinstance(fault.exception, KernelRefused):
        outcome.exit_code = 1
        outcome.diagnostics.append(diag(fault.exception.code, str(fault.exception),
                                        path=shown))
    elif fault is not None and isinstance(fault.exception, PortError):
        outcome.exit_code = 1
        outcome.diagnostics.append(diag(fault.exception.code, str(fault), path=shown,
                                        hint="a component may use only the topics its plan "
                                        "node declares"))
    elif fault is not None:
        outcome.exit_code = 3
        outcome.diagnostics.append(diag("OR504", str(fault), path=shown))
    return outcome


def _start_live(plan: RuntimePlan, settings: RunSettings, clock: Callable[[], float],
                shown: str) -> Any:
    """--foxglove: the live view's bus tap, None without it, or OR511 if it cannot serve."""
    if settings.foxglove is None:
        return None
    # Imported only for a live view: the Foxglove SDK loads here.
    from openral_cfg.live.foxglove import LiveView, LiveViewError

    try:
        return LiveView(plan, *settings.foxglove, clock=clock)
    except LiveViewError as exc:
        return diag("OR511", str(exc), path=shown, hint="give --foxglove a free port (e.g. "
                    "--foxglove 8766), or HOST:PORT with an address of this host")


ABORT_LINGER_S = 1.0  # after an abort, keep running this long (the robot is seen to stay)


def _grab_watch(plan: RuntimePlan, ctx: RuntimeContext, ex: Any,
                on_tick: OnTick | None) -> tuple[Any, OnTick | None]:
    """With --grab: a MuJoCo referee ticking after every step, and a stop once the task
    has finished (done, or aborted and lingered). Without: on_tick unchanged."""
    world = ctx.sim.world
    sim = plan.component("mujoco_sim")
    ctl_node = plan.component("task_controller")
    if plan.options.grab is None or world is None or sim is None or ctl_node is None:
        return None, on_tick
    from openral_cfg.runtime.grab_monitor import GrabMonitor

    monitor = GrabMonitor(world, sim.typed(MujocoSimParams), plan.options.grab)
    controller = _component(ex, ctl_node.name)
    aborted_at: list[float] = []

    def tick(t: float) -> bool | None:
        monitor.tick(t)
        stop = bool(on_tick(t)) if on_tick is not None else False
        task = getattr(controller, "task", None)
        if task is not None and task.phase == "done":
            return True
        if task is not None and task.phase == "aborted":
            aborted_at.append(t)
            return stop or t - aborted_at[0] >= ABORT_LINGER_S
        return stop

    return monitor, tick


def _grab_report(plan: RuntimePlan, ex: Any, monitor: Any) -> Any:
    from openral_cfg.runtime.report import GrabGraspEvent, GrabPhase

    ctl_node, kernel_node = plan.component("task_controller"), plan.component("safety_kernel")
    assert ctl_node is not None and kernel_node is not None
    task = getattr(_component(ex, ctl_node.name), "task", None)
    kernel = _component(ex, kernel_node.name)
    phases = tuple(GrabPhase(phase=r.phase, start_s=round(r.start, 4),
                             end_s=None if r.end is None else round(r.end, 4),
                             planning_ms=round(r.planning_ms, 2), detail=r.detail)
                   for r in (task.records if task is not None else ()))
    outcome = (task.outcome if task is not None and task.phase in ("done", "aborted")
               else f"still in phase {task.phase if task is not None else '?'}")
    return monitor.report(outcome, phases, getattr(kernel, "estop", None) is not None,
                          getattr(kernel, "accepted", 0), dict(getattr(kernel, "rejected", {})),
                          getattr(kernel, "grasp_verified_ticks", 0),
                          tuple(GrabGraspEvent(t_s=round(t, 4), reason=e.reason.value,
                                               track_id=e.track_id)
                                for t, e in getattr(kernel, "grasp_events", ())))


class _TopicWatch:
    """Bus tap: keeps the last detections and image for the overlay, nothing else."""

    def __init__(self, plan: RuntimePlan) -> None:
        cam = plan.detection_camera
        self.image_topic = cam.image_topic if cam else None
        detector = plan.component("object_detector")
        self.detections_topic = detector.params.get("detections_topic") if detector else None
        self.image: Image | None = None
        self.detections: Any = None

    def __call__(self, topic: str, msg: Any) -> None:
        if topic == self.image_topic:
            self.image = msg
        elif topic == self.detections_topic:
            self.detections = msg


def _collect(plan: RuntimePlan, settings: RunSettings, ctx: RuntimeContext, ex: Any,
             result: Any, wall: float, build_s: float, watch: _TopicWatch) -> RunOutcome:
    kernel_node = plan.component("safety_kernel")
    assert kernel_node is not None  # verify_plan guarantees it
    kernel = _component(ex, kernel_node.name)
    status: KernelStatus | None = getattr(kernel, "estop", None)
    estop = EStop(triggered=False)
    if status is not None:
        estop = EStop(triggered=True, step=status.step, sim_time=status.stamp,
                      kind=status.kind if status.kind in ("envelope", "self", "world") else None,
                      links=status.links, min_distance_m=status.min_distance_m,
                      cell=status.cell, detail=status.detail)
    runs = max(getattr(kernel, "checks_run", 0), 1)
    kernel_report = KernelReport(
        checks=plan.kernel.checks, world_voxel_enabled=plan.kernel.world_voxel_enabled,
        estop=estop, accepted_commands=getattr(kernel, "accepted", 0),
        rejected_commands=dict(getattr(kernel, "rejected", {})),
        check_ms_mean=getattr(kernel, "check_ms_total", 0.0) / runs,
        check_ms_max=getattr(kernel, "check_ms_max", 0.0),
    )
    objects = _world_objects(plan, ctx.bus)
    detected = tuple(
        DetectedObjectReport(label=o.label, xyz=_vec(o.xyz), extent=_vec(o.extent),
                             confidence=float(o.confidence), frame_id=o.frame_id,
                             track_id=o.track_id, observations=o.observations)
        for o in objects
    )
    recall = _recall(objects, settings.recall) if settings.recall is not None else None
    truth = _ground_truth(ctx, objects)
    timings = {name: ComponentTiming(calls=t.calls, total_ms=round(t.total_ms, 3),
                                     mean_ms=round(t.mean_ms, 4))
               for name, t in result.timings.items()}
    fault = None
    if result.fault is not None:
        f = result.fault
        fault = FaultReport(component=f.component_name, phase=f.phase, sim_time=f.sim_time,
                            message=f"{type(f.exception).__name__}: {f.exception}")
    report = RunReport(
        plan_hash=plan.plan_hash, robot=plan.robot.name, scene=plan.scene,
        options=plan.options, seed=settings.seed, duration_s=settings.duration_s,
        completed=result.fault is None, kernel=kernel_report, detected_objects=detected,
        recall=recall, ground_truth=truth,
        timing=TimingReport(sim_s=result.sim_time, wall_s=round(wall, 4),
                            build_s=round(build_s, 4),
                            rtf=round(result.sim_time / wall, 3) if wall > 0 else 0.0,
                            components=timings),
        topics=_topic_counts(plan, ctx.bus), fault=fault,
    )
    outcome = RunOutcome(exit_code=0, report=report, detection_image=watch.image,
                         detections=watch.detections)
    if watch.image is not None:
        try:
            outcome.image_from_map = ctx.tf.lookup(watch.image.frame_id, plan.robot.map_frame,
                                                   watch.image.stamp)
        except LookupError:
            outcome.image_from_map = None
    return outcome


def _component(ex: Any, name: str) -> Any:
    try:
        return ex.component(name)
    except KeyError:
        return None


def _vec(v: Any) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def _world_objects(plan: RuntimePlan, bus: Bus) -> tuple[DetectedObject, ...]:
    node = plan.component("world_state")
    if node is None:
        return ()
    latest = bus.latest(node.typed(WorldStateParams).objects_topic)
    return latest.objects if isinstance(latest, WorldObjects) else ()


def _recall(objects: tuple[DetectedObject, ...], label: str) -> RecallReport:
    from openral_cfg.runtime.recall import recall_object

    result = recall_object(objects, label)
    return RecallReport(label=label, found=result.found, reason=result.reason, matches=tuple(
        RecallMatch(label=m.label, match=m.match, xyz=_vec(m.xyz),
                    confidence=float(m.confidence), frame_id=m.frame_id)
        for m in result.matches))


def _ground_truth(ctx: RuntimeContext,
                  objects: tuple[DetectedObject, ...]) -> tuple[GroundTruthObject, ...]:
    world = ctx.sim.world
    if world is None:
        return ()
    out = []
    for label, xyz in world.ground_truth().items():
        same = [np.asarray(o.xyz) for o in objects if o.label == label]
        err = min(float(np.linalg.norm(p - xyz)) for p in same) if same else None
        out.append(GroundTruthObject(label=label, xyz=_vec(xyz),
                                     lift_error_m=None if err is None else round(err, 5)))
    return tuple(out)


def _topic_counts(plan: RuntimePlan, bus: Bus) -> dict[str, int]:
    topics = sorted({t for c in plan.components for t in (*c.publishes, *c.subscribes)})
    return {t: bus.count(t) for t in topics}


# -- artefacts --------------------------------------------------------------------------

def write_outputs(out_dir: Path, plan: RuntimePlan, outcome: RunOutcome) -> list[Path]:
    """plan.json, report.json, (when the detection camera produced an image)
    detection.png and (with --grab) grab.png; returns the paths written."""
    from openral_cfg.runtime.overlay import render_overlay

    # Everything is rendered before anything is written, so a failure while rendering
    # leaves the folder as it was; each file is then replaced atomically.
    files: dict[str, bytes] = {"plan.json": plan_to_json(plan).encode("utf-8")}
    if outcome.report is not None:
        files["report.json"] = report_to_json(outcome.report).encode("utf-8")
    if outcome.detection_image is not None and outcome.report is not None:
        png = io.BytesIO()
        render_overlay(outcome.detection_image, outcome.detections,
                       outcome.report.detected_objects, outcome.image_from_map).save(png, "PNG")
        files["detection.png"] = png.getvalue()
    if outcome.grab_image is not None:
        from PIL import Image as PilImage

        png = io.BytesIO()
        PilImage.fromarray(outcome.grab_image).save(png, "PNG")
        files["grab.png"] = png.getvalue()
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, data in files.items():
        write_bytes_atomically(out_dir / name, data)
        written.append(out_dir / name)
    return written


def report_to_json(report: RunReport) -> str:
    return json.dumps(report.model_dump(mode="json"), indent=2, sort_keys=True) + "\n"


def task_script_plan(plan: RuntimePlan, script: list[dict[str, Any]]) -> RuntimePlan:
    """A copy of ``plan`` whose task controller plays ``script``, resealed. For tests and
    demos that need motion; it goes through the same kernel as every command."""
    from openral_cfg.compiler.plan import seal

    comps = []
    for c in plan.components:
        if c.kind == "task_controller":
            params = TaskControllerParams.model_validate({**c.params, "script": script})
            c = c.model_copy(update={"params": params.model_dump(mode="json")})
        comps.append(c)
    return seal(plan.model_copy(update={"components": tuple(comps)}))
