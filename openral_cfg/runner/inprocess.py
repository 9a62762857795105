"""The run stage: RuntimePlan -> RunReport (+ the artefacts written by ``--out``).

Order matters and is the safety argument: the plan is verified (content hash, OR501;
its robot description's hash, OR531, or its signature, OR533/OR534; kernel posture and
wiring against the baseline, OR502; the plan re-derived from the description, OR530:
trust.py) before any component is constructed, so a tampered or weakened plan starts
nothing. Only then are the components
built (executor.build) and stepped; the safety kernel re-checks its posture in start().

Exit codes carried in ``RunOutcome.exit_code``: 0 the run completed (an E-stop is an
outcome, not a failure), 1 the plan was rejected, 3 a runtime fault (a component raised,
or the world could not be built).
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from openral_cfg.compiler.plan import RuntimePlan
from openral_cfg.compiler.verify import simulator_missing
from openral_cfg.contracts.messages import DetectedObject, Image, KernelStatus, WorldObjects
from openral_cfg.contracts.report import (
    ComponentTiming,
    FaultReport,
    PipelineReport,
    RecordingReport,
    RunReport,
)
from openral_cfg.diagnostics import Diagnostic, diag
from openral_cfg.kinds import mujoco_sim as sim_kind
from openral_cfg.kinds import object_detector as detector_kind
from openral_cfg.kinds import safety_kernel as kernel_kind
from openral_cfg.kinds import task_controller as controller_kind
from openral_cfg.kinds import world_state as world_state_kind
from openral_cfg.kinds.mujoco_sim import MujocoSimParams
from openral_cfg.kinds.task_controller import TaskControllerParams
from openral_cfg.kinds.world_state import WorldStateParams
from openral_cfg.runner.report import (
    grab_report,
    ground_truth_report,
    kernel_grab_state,
    kernel_report,
    plan_topics,
    run_report,
)
from openral_cfg.runner.terminate import last_resort
from openral_cfg.runtime import executor as executor_mod
from openral_cfg.runtime.bus import Bus
from openral_cfg.runtime.component import RuntimeContext
from openral_cfg.runtime.pipeline import ProcessStage, drop_live_state, process_stage
from openral_cfg.runtime.ports import PortError
from openral_cfg.safety.verification import KernelRefused, PlanVerification
from openral_cfg.trust import verify_for_run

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
    # --require-signature PUBKEY: the plan must be signed by this key (trust.py).
    require_signature: Path | None = None
    foxglove: tuple[str, int] | None = None  # (host, port): live view (live/foxglove.py)
    # Tests of a pipelined run (runtime/pipeline.py): (component, sim time, "raise" |
    # "exit" | "skip") makes that component raise in the worker, or the worker exit, or
    # the component go quiet, from then on.
    pipeline_fault_at: tuple[str, float, str] | None = None
    # Tests: the frames the worker renders, pickled to this file (runtime/pipeline.py).
    pipeline_render_log: Path | None = None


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

# -- running ----------------------------------------------------------------------------

def run_plan(plan: RuntimePlan, settings: RunSettings, on_tick: OnTick | None = None,
             shown: str = "<plan>") -> RunOutcome:
    # The kernel's model is re-derived from the robot description found in robots_dir
    # (or the plan's signature checked): trust.py, compiler/verify.py.
    token = verify_for_run(plan, settings.robots_dir, settings.require_signature, shown)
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
        from openral_cfg.wire.record import Recorder, RecordError, select_topics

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
    try:
        with (last_resort(recorder.kill_now) if recorder is not None
              else contextlib.nullcontext()):
            outcome = _run_verified(plan, settings, on_tick, shown, token, bus, recorder,
                                    clock, live)
    finally:
        # Whatever ended the run (an exception, Ctrl-C, SIGTERM made an exception by
        # `openral run`): a bag not closed by now is partial and goes (a no-op once closed).
        if recorder is not None:
            recorder.abort()
        if live is not None:  # idempotent: a closed view stays closed
            live.close()
    if recorder is not None:
        outcome.diagnostics[:0] = [diag(
            "OR526", f"removed {folder}, a partial bag a killed run left beside "
            f"{settings.record}", path=str(folder)) for folder in recorder.leftovers_removed]
    return outcome


def _run_verified(plan: RuntimePlan, settings: RunSettings, on_tick: OnTick | None,
                  shown: str, token: PlanVerification, bus: Bus, recorder: Any,
                  clock: list[Any], live: Any = None) -> RunOutcome:
    """run_plan once the plan is verified and the recorder and live view (if any)
    started."""
    ctx = RuntimeContext(bus=bus, seed=settings.seed, robots_dir=settings.robots_dir,
                         scenes_dir=settings.scenes_dir, plan_hash=plan.plan_hash,
                         verification=token)
    taps = _TopicWatch(plan)
    bus.add_tap(taps)
    t_build = time.perf_counter()
    renderer = _single_render_thread() if plan.pipeline is not None else contextlib.nullcontext()
    renderer.__enter__()
    try:
        ex = executor_mod.build(plan, ctx, stage=_stage_factory(
            plan, settings, trees_read=recorder is not None or live is not None))
    except BaseException as exc:
        renderer.__exit__(None, None, None)
        if not isinstance(exc, executor_mod.BuildError):
            raise
        if recorder is not None:
            recorder.abort()
        if live is not None:
            live.close()
        code = exc.code or ("OR505" if "MuJoCo" in str(exc) or "MJCF" in str(exc) else "OR504")
        # A port violation is the plan's wiring refused (1); anything else a fault (3).
        return RunOutcome(exit_code=1 if exc.code else 3,
                          diagnostics=[diag(code, str(exc), path=shown)])
    stage = ex.stage
    with ex, (last_resort(stage.kill_now) if isinstance(stage, ProcessStage)
              else contextlib.nullcontext()):
        # start() (renderer contexts, initial poses) counts as setup, not as stepping:
        # the RTF is about the steady state. A start fault is returned by run() below.
        clock[0] = lambda: ex.now
        try:
            started = ex.start()  # the bridge makes its GL contexts here
        finally:
            renderer.__exit__(None, None, None)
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


# A pipelined run renders on one thread: llvmpipe (software EGL) otherwise rasterises on
# every core, and its second thread then takes the core the perception worker runs on
# (a 320x240 frame: 8.6 ms on two threads, 10.4 ms on one; the README run pipelined:
# RTF 4.7 with one render thread, 4.1 with two). llvmpipe reads the setting once, when
# the process makes its first GL context: a process that rendered before keeps its
# setting, and one set by the user is kept.
RENDER_THREADS_ENV = "LP_NUM_THREADS"


@contextlib.contextmanager
def _single_render_thread() -> Any:
    import os

    if RENDER_THREADS_ENV in os.environ:
        yield
        return
    os.environ[RENDER_THREADS_ENV] = "1"
    try:
        yield
    finally:
        os.environ.pop(RENDER_THREADS_ENV, None)


def _stage_factory(plan: RuntimePlan, settings: RunSettings, trees_read: bool) -> Any:
    """The perception worker of a pipelined plan (None: the serial run). ``trees_read``:
    a recorder or live view encodes the octree, so its worker snapshots each tree; they
    read the camera topics too, so its cameras render on the main loop."""
    if plan.pipeline is None:
        return None
    cameras = worker_cameras(plan, main_readers=trees_read)
    log = str(settings.pipeline_render_log) if settings.pipeline_render_log else None
    if not trees_read:
        return process_stage(prepare=drop_live_state, fault_at=settings.pipeline_fault_at,
                             worker_cameras=cameras, render_log=log)
    # Only a run that encodes octrees loads the wire module in its worker.
    from openral_cfg.wire.convert import detached

    return process_stage(prepare=detached, fault_at=settings.pipeline_fault_at,
                         worker_cameras=cameras, render_log=log)


def worker_cameras(plan: RuntimePlan, main_readers: bool) -> tuple[str, ...]:
    """Where each camera renders, decided here and only here: the plan names the cameras
    only its pipeline stage reads (compiler/pipeline.py), and they render in the worker
    unless a recorder or live view (``main_readers``) takes the bridge's topics on the
    main bus; then every camera renders on the main loop, as in the serial run."""
    if plan.pipeline is None or main_readers:
        return ()
    return plan.pipeline.worker_cameras


def pipeline_report(plan: RuntimePlan, ex: Any) -> PipelineReport:
    stage = getattr(ex, "stage", None)
    if plan.pipeline is None or not isinstance(stage, ProcessStage):
        return PipelineReport(mode="serial")
    offload = stage.offload
    return PipelineReport(mode="pipelined", latency_s=plan.pipeline.latency_s,
                          latency_ticks=plan.pipeline.latency_ticks,
                          components=plan.pipeline.components, jobs=stage.jobs,
                          delivered=stage.delivered,
                          worker_cameras=tuple(sorted(offload.cameras)) if offload else ())


def _worker_render_timing(ex: Any) -> ComponentTiming | None:
    stage = getattr(ex, "stage", None)
    if not isinstance(stage, ProcessStage) or stage.offload is None:
        return None
    n = stage.render_frames
    return ComponentTiming(calls=n, total_ms=round(stage.render_ms, 3),
                           mean_ms=round(stage.render_ms / n, 4) if n else 0.0)


def _topic_counts(plan: RuntimePlan, ctx: RuntimeContext) -> dict[str, int]:
    """Messages per plan topic: the run's bus, plus what the worker published in the
    main loop's stead (its renders, counted when handed over, as the bridge would have
    published them then)."""
    offload = ctx.sim.offload
    extra = offload.published if offload is not None else {}
    return {t: ctx.bus.count(t) + extra.get(t, 0) for t in plan_topics(plan)}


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


def _grab_watch(plan: RuntimePlan, ctx: RuntimeContext, ex: Any,
                on_tick: OnTick | None) -> tuple[Any, OnTick | None]:
    """With --grab: a MuJoCo referee ticking after every step, and a stop once the task
    has finished (done, or aborted and lingered: TaskController.run_may_end, the rule a
    DDS run ends by too). Without: on_tick unchanged."""
    world = ctx.sim.world
    sim = plan.component(sim_kind.KIND.name)
    ctl_node = plan.component(controller_kind.KIND.name)
    if plan.options.grab is None or world is None or sim is None or ctl_node is None:
        return None, on_tick
    from openral_cfg.sim.grab_monitor import GrabMonitor

    monitor = GrabMonitor(world, sim.typed(MujocoSimParams), plan.options.grab)
    controller = _component(ex, ctl_node.name)
    # A progress reporter that takes words (commands/run._Progress.status) is told what
    # the task is doing whenever that changes: before a plan is made, not after.
    status = getattr(on_tick, "status", None)
    said: list[str] = [""]

    def tick(t: float) -> bool | None:
        monitor.tick(t)
        task = getattr(controller, "task", None)
        if status is not None and task is not None and task.records:
            now = task_status(task)
            if now != said[0]:
                said[0] = now
                status(now)
        stop = bool(on_tick(t)) if on_tick is not None else False
        ends = getattr(controller, "run_may_end", None)
        return stop or (ends is not None and ends(t))

    return monitor, tick


def task_status(task: Any) -> str:
    """What the grab task is doing, in a few words: its phase and the phase's detail;
    planning is said before it starts (the plan is made on the next tick)."""
    r = task.records[-1]
    words = {"recall": "looking for the object", "search": "searching",
             "plan": "planning the grasp", "carry": "arm to the carry posture",
             "navigate": "driving to the standoff", "pregrasp": "to the pre-grasp",
             "approach": "approaching", "retreat": "backing off to the standoff",
             "close": "closing the gripper", "lift": "lifting",
             "hold": "holding", "done": "done", "aborted": "aborted"}.get(r.phase, r.phase)
    return f"{words}: {r.detail}" if r.detail else words


def _grab_report(plan: RuntimePlan, ex: Any, monitor: Any) -> Any:
    ctl_node = plan.component(controller_kind.KIND.name)
    kernel_node = plan.component(kernel_kind.KIND.name)
    assert ctl_node is not None and kernel_node is not None
    controller = _component(ex, ctl_node.name)
    state = getattr(controller, "grab_state", None)
    return grab_report(monitor, state() if state is not None else None,
                       kernel_grab_state(_component(ex, kernel_node.name)))


class _TopicWatch:
    """Bus tap: keeps the last detections and image for the overlay, nothing else."""

    def __init__(self, plan: RuntimePlan) -> None:
        cam = plan.detection_camera
        self.image_topic = cam.image_topic if cam else None
        detector = plan.component(detector_kind.KIND.name)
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
    kernel_node = plan.component(kernel_kind.KIND.name)
    assert kernel_node is not None  # verify_plan guarantees it
    kernel = _component(ex, kernel_node.name)
    status: KernelStatus | None = getattr(kernel, "estop", None)
    counters = {
        "accepted": getattr(kernel, "accepted", 0),
        "rejected": getattr(kernel, "rejected", {}),
        "checks_run": getattr(kernel, "checks_run", 0),
        "check_ms_total": getattr(kernel, "check_ms_total", 0.0),
        "check_ms_max": getattr(kernel, "check_ms_max", 0.0),
        "estop": None if status is None else {
            "step": status.step, "sim_time": status.stamp, "kind": status.kind,
            "links": status.links, "min_distance_m": status.min_distance_m,
            "cell": status.cell, "detail": status.detail, "extra": status.extra},
    }
    objects = _world_objects(plan, ctx.bus)
    world = ctx.sim.world
    truth = () if world is None else ground_truth_report(world.ground_truth().items(), objects)
    timings = {name: ComponentTiming(calls=t.calls, total_ms=round(t.total_ms, 3),
                                     mean_ms=round(t.mean_ms, 4))
               for name, t in result.timings.items()}
    fault = None
    if result.fault is not None:
        f = result.fault
        fault = FaultReport(component=f.component_name, phase=f.phase, sim_time=f.sim_time,
                            message=f"{type(f.exception).__name__}: {f.exception}")
    report = run_report(
        plan, seed=settings.seed, duration_s=settings.duration_s, recall=settings.recall,
        completed=result.fault is None, kernel=kernel_report(plan, counters), objects=objects,
        truth=truth, sim_s=result.sim_time, wall_s=wall, build_s=build_s, timings=timings,
        topics=_topic_counts(plan, ctx), fault=fault, pipeline=pipeline_report(plan, ex),
        pipeline_main_ms=round(ex.stage_timing.total_ms, 3) if ex.stage is not None else None,
        worker_render=_worker_render_timing(ex))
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


def _world_objects(plan: RuntimePlan, bus: Bus) -> tuple[DetectedObject, ...]:
    node = plan.component(world_state_kind.KIND.name)
    if node is None:
        return ()
    latest = bus.latest(node.typed(WorldStateParams).objects_topic)
    return latest.objects if isinstance(latest, WorldObjects) else ()


def task_script_plan(plan: RuntimePlan, script: list[dict[str, Any]]) -> RuntimePlan:
    """A copy of ``plan`` whose task controller plays ``script``, resealed. For tests and
    demos that need motion; it goes through the same kernel as every command."""
    from openral_cfg.compiler.plan import seal

    comps = []
    for c in plan.components:
        if c.kind == controller_kind.KIND.name:
            params = TaskControllerParams.model_validate({**c.params, "script": script})
            c = c.model_copy(update={"params": params.model_dump(mode="json")})
        comps.append(c)
    return seal(plan.model_copy(update={"components": tuple(comps)}))
