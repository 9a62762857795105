"""RunReport: what one `openral run` did, as data (JSON Schema: schemas/report.schema.json).

The report is built from the plan, the bus and the components after the run; it never
reads robot.yaml. ``docs/report.md`` explains how to read each field.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from openral_cfg import topics as T
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.contracts.params import KernelCheck

REPORT_VERSION = 1
Vec3 = tuple[float, float, float]


class ReportModel(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class EStop(ReportModel):
    triggered: bool
    step: int | None = None  # kernel tick (1 = its first) at which it latched
    sim_time: float | None = None
    kind: Literal["envelope", "self", "world"] | None = None
    links: tuple[str, ...] = ()  # links (self/world) or the joint (envelope)
    min_distance_m: float | None = None  # clearance when it tripped (negative = overlap)
    cell: tuple[int, int, int] | None = None  # world: the voxel grid cell (i, j, k)
    detail: str = ""
    # world: the kernel's margin and half its grid's voxel diagonal. A cell trips when its
    # centre is within margin + half diagonal of a capsule's surface; min_distance_m is
    # that centre distance minus the half diagonal.
    margin_m: float | None = None
    voxel_half_diagonal_m: float | None = None


class KernelReport(ReportModel):
    checks: tuple[KernelCheck, ...]
    world_voxel_enabled: bool
    estop: EStop
    accepted_commands: int = 0
    # Commands not forwarded, by reason (no_grid, stale, over_capacity, nan, tf, ...,
    # "estopped" = refused because the E-stop was latched).
    rejected_commands: dict[str, int] = Field(default_factory=dict)
    check_ms_mean: float = 0.0
    check_ms_max: float = 0.0


class DetectedObjectReport(ReportModel):
    label: str
    xyz: Vec3
    extent: Vec3
    confidence: float
    frame_id: str
    track_id: int = 0
    observations: int = 0
    # The object's own box from the depth cloud (none until measured): centre, (along its
    # axis, across it, height) and the axis's heading in degrees, in (-90, 90].
    geometry_centre: Vec3 | None = None
    geometry_size: Vec3 | None = None
    geometry_yaw_deg: float | None = None
    held: bool = False  # in the grab task's hand at the end (topics.HELD)


class RecallMatch(ReportModel):
    label: str
    match: Literal["exact", "substring"]
    xyz: Vec3  # map frame
    confidence: float
    frame_id: str


class RecallReport(ReportModel):
    label: str
    found: bool
    reason: str = ""  # why nothing was found (empty when found)
    matches: tuple[RecallMatch, ...] = ()  # best first


class GroundTruthObject(ReportModel):
    label: str
    xyz: Vec3  # geometric centre in the map frame (= the MuJoCo world in sim)
    # Distance from the nearest detected object of the same label; None if not detected.
    lift_error_m: float | None = None


class ComponentTiming(ReportModel):
    calls: int
    total_ms: float
    mean_ms: float


class TimingReport(ReportModel):
    sim_s: float
    wall_s: float  # stepping only
    build_s: float = 0.0  # constructing and starting components (model, renderers)
    rtf: float  # sim seconds per wall second while stepping
    # A pipelined run's components of the perception stage are timed in the worker.
    components: dict[str, ComponentTiming] = Field(default_factory=dict)
    # A pipelined run: wall ms of the main loop at the stage's place (waiting for a
    # result that is due, delivering it, handing over the next inputs).
    pipeline_main_ms: float | None = None
    # A pipelined run rendering cameras in its worker (PipelineReport.worker_cameras):
    # the frames it rendered, of the jobs delivered, and their wall ms, timed there.
    worker_render: ComponentTiming | None = None


class PipelineReport(ReportModel):
    """How the in-process run stepped its perception (docs/runtime.md, "Pipelined run")."""

    mode: Literal["serial", "pipelined"]
    # Pipelined: results of tick k delivered at tick k + latency_ticks (sim time).
    latency_s: float = 0.0
    latency_ticks: int = 0
    components: tuple[str, ...] = ()  # stepped by the worker process
    jobs: int = 0  # ticks whose inputs were handed to the worker
    delivered: int = 0  # results delivered (a job in flight at the end never is)
    # The sensor bridge's cameras the worker rendered (runtime/render_offload.py); the others
    # render on the main loop, as in the serial run.
    worker_cameras: tuple[str, ...] = ()


class FaultReport(ReportModel):
    component: str
    phase: str
    sim_time: float
    message: str


class RecordingReport(ReportModel):
    """The rosbag2 bag `--record` wrote: where, how big, messages per topic (the plan's
    selected topics, /clock and the derived camera_info / viz topics)."""

    path: str
    storage: Literal["mcap"] = "mcap"
    size_bytes: int
    messages: dict[str, int]
    types: dict[str, str]


class DdsProcessReport(ReportModel):
    name: str  # the process (its host kind)
    components: tuple[str, ...]
    pid: int
    end: str  # completed | fault | clock_lost | terminated | not_matched | no result
    ticks: int  # ticks it stepped
    sim_time: float  # the sim time of its last tick
    dead_peers: tuple[str, ...] = ()  # processes it stopped waiting for


class ForeignWriterReport(ReportModel):
    """A writer outside the plan on a single-publisher topic (OR547): its samples were
    dropped and the topic held by every process that reads it (docs/ros2.md)."""

    topic: str
    guid: str  # the writer's DDS GUID ("handle:..." if it left before it could be asked)
    first_seen_sim_time: float  # sim time of the first pump that took one of its samples
    samples_dropped: int  # the most any one reader dropped
    seen_by: tuple[str, ...]  # the processes whose readers dropped them


class DdsReport(ReportModel):
    """How a `--transport dds` run went: one process per component (docs/runtime.md)."""

    domain_id: int
    startup_s: float | None  # first process started -> first /clock tick (wall)
    died: str | None = None  # the first process to end before the run did
    # the first process dropped from the lockstep (or whose clock stood still) while alive
    stalled: str | None = None
    kernel_reaction: str = ""  # what the kernel and the simulator did (words)
    processes: tuple[DdsProcessReport, ...] = ()
    foreign_writers: tuple[ForeignWriterReport, ...] = ()


class GrabPhase(ReportModel):
    phase: str
    start_s: float
    end_s: float | None
    planning_ms: float
    detail: str = ""


class GrabView(ReportModel):
    """One view of the search (the label was not in the world state at the start)."""

    t_s: float  # sim time the view began (its motion started)
    base_xy_yaw: tuple[float, float, float]  # map frame, yaw in degrees
    # "look" (the posture that hides the least of the cameras' views, task/views.py),
    # "carry" (where the cameras' mounts are not known) or "as it was"
    arm: str
    seen: bool  # the label was in the world state during the view
    detail: str = ""


class GrabContact(ReportModel):
    robot_geom: str  # "body/geom" of the robot side
    other_geom: str
    first_s: float
    allowed: bool  # fingers with the object, or base with the floor


class GrabGraspEvent(ReportModel):
    """What the kernel made of a grasp declaration, or why its grant ended (HZ-012)."""

    t_s: float
    reason: str  # kernel_core.GraspReason value (grasp_accepted, grasp_no_track, ...)
    track_id: int


# Why a grab failed, as one word (``GrabReport.cause_kind``; docs/grab.md). What the task
# aborted on (task/grab.py sets it with its sentence, never parsed from it):
GrabAbortKind = Literal[
    "not_found",  # the label never reached the world state (after the search, if on)
    "lost",  # the object left the world state after it was found
    "too_wide",  # the grasp choice refused the object (wider than the gripper opens)
    "out_of_reach",  # nothing failed but the arm's reach, from every free base pose
    "no_base_pose",  # no standoff whose footprint is free with a base path to it
    "no_arm_plan",  # base poses there were, but no arm plan from them (IK, clearance),
    # or the plan stopped clearing the voxel map at its recheck and re-plans are spent
    "no_map",  # no voxel map to plan on
    "moved",  # the object kept moving: the re-plans are spent
    "not_reached",  # the hand did not get to the grasp pose (a finger on a rim)
]
# ... and what the referee and the kernel say, first in this order when several apply:
# "estop", "forbidden_contact", then the task's abort, "unfinished" (the task neither
# done nor aborted at the end), "not_held" (done, but not held 5 cm up for the last
# second), "no_object" (nothing labelled so to measure).
GrabCauseKind = Literal[GrabAbortKind, "estop", "forbidden_contact", "unfinished", "not_held",
                        "no_object"]


class GrabReport(ReportModel):
    """`--grab`: what the task did (its own phases) and what MuJoCo says happened. The task
    never reads these; they are measured by the runner from the simulator."""

    label: str
    success: bool
    outcome: str  # "done", or why the task aborted / what failed
    failures: tuple[str, ...] = ()
    cause_kind: GrabCauseKind | None = None  # None iff success (or an old report)
    phases: tuple[GrabPhase, ...] = ()
    views: tuple[GrabView, ...] = ()  # the search's views, in order (none: found at once)
    time_to_grasp_s: float | None = None  # sim time at which the lift phase began
    rest_height_m: float | None = None  # the object's centre of mass z at start (MuJoCo)
    final_height_m: float | None = None
    min_height_last_1s_m: float | None = None
    contacts: tuple[GrabContact, ...] = ()
    kernel_estop: bool = False
    kernel_accepted: int = 0
    kernel_rejected: dict[str, int] = Field(default_factory=dict)
    grasp_exclusion_ticks: int = 0  # kernel ticks that ran the split (hand) check
    grasp_events: tuple[GrabGraspEvent, ...] = ()  # the kernel's grasp verdicts, in order


class RunReport(ReportModel):
    report_version: Literal[1] = REPORT_VERSION
    plan_hash: str
    robot: str
    scene: str | None
    options: LaunchOptions
    seed: int
    duration_s: float
    completed: bool  # ran the requested duration without a component fault
    kernel: KernelReport
    detected_objects: tuple[DetectedObjectReport, ...] = ()
    recall: RecallReport | None = None
    ground_truth: tuple[GroundTruthObject, ...] = ()
    timing: TimingReport
    topics: dict[str, int] = Field(default_factory=dict)  # messages published per topic
    fault: FaultReport | None = None
    recording: RecordingReport | None = None
    dds: DdsReport | None = None  # set by `--transport dds` runs only
    grab: GrabReport | None = None
    pipeline: PipelineReport | None = None  # set by in-process runs


# What each refusal counter means, in words (KernelReport.rejected_commands keys).
_REFUSED_WORDS = {
    "estopped": "while E-stopped", "world": "world voxel hit", "self": "self-collision",
    "envelope": "outside the envelope", "nan": "no usable joint state",
    "no_grid": "no voxel grid yet", "stale": "voxel grid too old",
    "over_capacity": "voxel grid unusable", "tf": "no transform to the grid",
    "superseded": "superseded by a newer command",
}


def refused_words(counts: dict[str, int]) -> str:
    """", 51 refused (50 while E-stopped, 1 world voxel hit)", or "" when none was."""
    if not counts:
        return ""
    parts = ", ".join(f"{n} {_REFUSED_WORDS.get(kind, kind)}"
                      for kind, n in sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])))
    return f", {sum(counts.values())} refused ({parts})"


def _cm(metres: float) -> str:
    return f"{metres * 100:.1f} cm"


def estop_sentence(e: EStop) -> str:
    """The E-stop in words: "E-stop at step 1 (t=0.000 s): panda_link7 is 3.4 cm from a
    voxel; the margin is 6.3 cm (...)". The voxel distance is from the capsule's surface
    to the cell's centre and the margin the kernel's plus half a voxel diagonal, the
    terms the kernel's test is in (runtime/collision.py)."""
    head = f"E-stop at step {e.step} (t={e.sim_time:.3f} s): "
    link = " and ".join(e.links) or "a link"
    if (e.kind == "world" and e.min_distance_m is not None and e.margin_m is not None
            and e.voxel_half_diagonal_m is not None):
        half = e.voxel_half_diagonal_m
        voxel = 2.0 * half / 3.0 ** 0.5
        cell = f" (cell {', '.join(str(i) for i in e.cell)})" if e.cell is not None else ""
        return (f"{head}{link} is {_cm(e.min_distance_m + half)} from a voxel{cell}; the "
                f"margin is {_cm(e.margin_m + half)} ({_cm(e.margin_m)} plus half a "
                f"{_cm(voxel)} voxel's diagonal)")
    if e.kind == "self" and e.min_distance_m is not None and e.min_distance_m < 0:
        return f"{head}{e.detail} (by {_cm(-e.min_distance_m)})"
    return head + (e.detail or f"{e.kind or 'a check'} tripped on {link}")


def render_text(report: RunReport) -> str:
    """A short summary for people; the JSON report is the complete record."""
    k = report.kernel
    lines = [
        f"run {report.robot} in {report.scene or 'an empty world'}: "
        f"{report.timing.sim_s:.2f} s sim in {report.timing.wall_s:.2f} s wall "
        f"(rtf {report.timing.rtf:.2f}), plan {report.plan_hash[:12]}",
        f"kernel: {', '.join(k.checks)}; {k.accepted_commands} commands forwarded"
        + refused_words(k.rejected_commands),
    ]
    pipe = report.pipeline
    if pipe is not None and pipe.mode == "pipelined":
        lines.append(f"perception pipelined in a worker process: results {pipe.latency_s:g} s "
                     f"({pipe.latency_ticks} ticks) after their inputs, {pipe.delivered} of "
                     f"{pipe.jobs} delivered")
    e = k.estop
    if e.triggered:
        lines.append(estop_sentence(e))
    else:
        lines.append("no E-stop")
    voxels = report.topics.get(T.WORLD_VOXELS, 0)
    lines.append(f"world voxel grids published: {voxels}")
    if report.detected_objects:
        lines.append("detected objects:")
        truth = {g.label: g for g in report.ground_truth}
        for o in report.detected_objects:
            err = truth.get(o.label)
            tail = (f"  (lift error {err.lift_error_m * 100:.1f} cm)"
                    if err is not None and err.lift_error_m is not None else "")
            held = "  held" if o.held else ""
            lines.append(f"  {o.label:<12} ({o.xyz[0]:+.3f}, {o.xyz[1]:+.3f}, {o.xyz[2]:+.3f}) "
                         f"{o.frame_id} conf {o.confidence:.2f}{held}{tail}")
    else:
        lines.append("detected objects: none")
    if report.recall is not None:
        r = report.recall
        where = "; ".join(f"({m.xyz[0]:+.3f}, {m.xyz[1]:+.3f}, {m.xyz[2]:+.3f})"
                          for m in r.matches)
        lines.append(f"recall {r.label!r}: "
                     + (f"found {where}" if r.found else f"not found ({r.reason})"))
    if report.grab is not None:
        g = report.grab
        lines.append(f"grab {g.label!r}: {'SUCCESS' if g.success else 'FAILED'} ({g.outcome})"
                     + (f"; {'; '.join(g.failures)}" if g.failures else ""))
        lines.append("  phases: " + ", ".join(f"{p.phase}@{p.start_s:.2f}s" for p in g.phases))
        if g.views:
            lines.append(f"  search: {len(g.views)} views: " + "; ".join(
                f"{v.t_s:.1f}s base ({v.base_xy_yaw[0]:.2f}, {v.base_xy_yaw[1]:.2f}, "
                f"{v.base_xy_yaw[2]:.0f} deg) arm {v.arm}" + (" seen" if v.seen else "")
                + (f" [{v.detail}]" if v.detail else "") for v in g.views))
        if g.rest_height_m is not None and g.final_height_m is not None:
            rise = (g.final_height_m - g.rest_height_m) * 100
            lines.append(f"  object height: rest {g.rest_height_m:.3f} m, final "
                         f"{g.final_height_m:.3f} m ({rise:+.1f} cm)")
        bad = [c for c in g.contacts if not c.allowed]
        lines.append(f"  robot contacts: {len(g.contacts)} pairs, forbidden {len(bad)}"
                     + (f": {bad[0].robot_geom} with {bad[0].other_geom} at {bad[0].first_s:.2f}s"
                        if bad else ""))
    if report.fault is not None:
        f = report.fault
        lines.append(f"FAULT in {f.component} ({f.phase}, t={f.sim_time:.3f} s): {f.message}")
    if report.dds is not None:
        d = report.dds
        start = f", start-up {d.startup_s:.2f} s" if d.startup_s is not None else ""
        lines.append(f"dds: domain {d.domain_id}, {len(d.processes)} processes{start}; "
                     + ", ".join(f"{p.name} {p.end}" for p in d.processes))
        if d.died is not None:
            lines.append(f"process died: {d.died}; {d.kernel_reaction}")
        elif d.stalled is not None:
            lines.append(f"process stalled: {d.stalled}; {d.kernel_reaction}")
        for fw in d.foreign_writers[:5]:
            lines.append(f"foreign writer on {fw.topic}: {fw.guid}, first at "
                         f"t={fw.first_seen_sim_time:.2f} s, {fw.samples_dropped} samples "
                         f"dropped by {', '.join(fw.seen_by)}")
        if len(d.foreign_writers) > 5:
            lines.append(f"... and {len(d.foreign_writers) - 5} more foreign writers "
                         "(the JSON report lists every one)")
    if report.recording is not None:
        rec = report.recording
        lines.append(f"recorded {sum(rec.messages.values())} messages on "
                     f"{len(rec.messages)} topics to {rec.path} "
                     f"({rec.size_bytes / 1e6:.1f} MB)")
    costly = sorted(report.timing.components.items(), key=lambda kv: -kv[1].total_ms)[:4]
    if costly:
        lines.append("cost: " + ", ".join(f"{n} {c.mean_ms:.2f} ms/step" for n, c in costly))
    return "\n".join(lines)
