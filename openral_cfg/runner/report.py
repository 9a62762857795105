"""The one report builder of both runners: a ``RunReport`` from what a run observed.

The in-process runner reads its observations from the live components and the bus; the
DDS runner from each process's result file. Both hand them here in the same plain
shapes (the kernel's counters and E-stop as a mapping, the world state's objects, the
simulator's ground truth, per-component timings and per-topic counts), so the two
transports cannot describe the same run differently.
"""

from __future__ import annotations

import math
import typing
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from openral_cfg.compiler.plan import RuntimePlan
from openral_cfg.contracts.messages import DetectedObject
from openral_cfg.contracts.report import (
    ComponentTiming,
    DdsReport,
    DetectedObjectReport,
    EStop,
    FaultReport,
    GrabAbortKind,
    GrabCauseKind,
    GrabGraspEvent,
    GrabPhase,
    GrabReport,
    GrabView,
    GroundTruthObject,
    KernelReport,
    PipelineReport,
    RecallMatch,
    RecallReport,
    RunReport,
    TimingReport,
)

ESTOP_KINDS = ("envelope", "self", "world")


def vec3(v: Any) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def estop_report(e: Mapping[str, Any] | None) -> EStop:
    """The kernel's latched E-stop (``step``, ``sim_time``, ``kind``, ``links``,
    ``min_distance_m``, ``cell``, ``detail``, and in ``extra`` the check's ``margin_m`` and
    ``voxel_half_diagonal_m``), or none."""
    if not e:
        return EStop(triggered=False)
    cell = e.get("cell")
    return EStop(triggered=True, step=e.get("step"), sim_time=e.get("sim_time"),
                 kind=e["kind"] if e.get("kind") in ESTOP_KINDS else None,
                 links=tuple(e.get("links") or ()), min_distance_m=e.get("min_distance_m"),
                 cell=tuple(cell) if cell is not None else None, detail=e.get("detail", ""),
                 margin_m=(e.get("extra") or {}).get("margin_m"),
                 voxel_half_diagonal_m=(e.get("extra") or {}).get("voxel_half_diagonal_m"))


def kernel_report(plan: RuntimePlan, counters: Mapping[str, Any]) -> KernelReport:
    """From the kernel's counters: ``accepted``, ``rejected`` (reason -> count),
    ``checks_run``, ``check_ms_total``, ``check_ms_max`` and ``estop``."""
    runs = max(int(counters.get("checks_run", 0)), 1)
    return KernelReport(
        checks=plan.kernel.checks, world_voxel_enabled=plan.kernel.world_voxel_enabled,
        estop=estop_report(counters.get("estop")),
        accepted_commands=int(counters.get("accepted", 0)),
        rejected_commands=dict(counters.get("rejected", {})),
        check_ms_mean=float(counters.get("check_ms_total", 0.0)) / runs,
        check_ms_max=float(counters.get("check_ms_max", 0.0)))


def detected_report(objects: Iterable[DetectedObject]) -> tuple[DetectedObjectReport, ...]:
    return tuple(
        DetectedObjectReport(
            label=o.label, xyz=vec3(o.xyz), extent=vec3(o.extent),
            confidence=float(o.confidence), frame_id=o.frame_id, track_id=o.track_id,
            observations=o.observations,
            geometry_centre=None if o.geometry_centre is None else vec3(o.geometry_centre),
            geometry_size=None if o.geometry_size is None else vec3(o.geometry_size),
            geometry_yaw_deg=None if o.geometry_yaw is None
            else round(math.degrees(o.geometry_yaw), 3), held=o.held)
        for o in objects)


def recall_report(objects: tuple[DetectedObject, ...], label: str) -> RecallReport:
    from openral_cfg.perception.recall import recall_object

    result = recall_object(objects, label)
    return RecallReport(label=label, found=result.found, reason=result.reason, matches=tuple(
        RecallMatch(label=m.label, match=m.match, xyz=vec3(m.xyz),
                    confidence=float(m.confidence), frame_id=m.frame_id)
        for m in result.matches))


def ground_truth_report(truth: Iterable[tuple[str, Any]],
                        objects: tuple[DetectedObject, ...]) -> tuple[GroundTruthObject, ...]:
    """Each simulated object (label, xyz) with the lift error of the nearest same-label
    object the world state reports."""
    out = []
    for label, xyz in truth:
        same = [np.asarray(o.xyz) for o in objects if o.label == label]
        err = min(float(np.linalg.norm(p - np.asarray(xyz))) for p in same) if same else None
        out.append(GroundTruthObject(label=label, xyz=vec3(xyz),
                                     lift_error_m=None if err is None else round(err, 5)))
    return tuple(out)


def plan_topics(plan: RuntimePlan) -> list[str]:
    return sorted({t for c in plan.components for t in (*c.publishes, *c.subscribes)})


def run_report(plan: RuntimePlan, *, seed: int, duration_s: float, recall: str | None,
               completed: bool, kernel: KernelReport, objects: tuple[DetectedObject, ...],
               truth: tuple[GroundTruthObject, ...], sim_s: float, wall_s: float,
               build_s: float, timings: Mapping[str, ComponentTiming],
               topics: Mapping[str, int], fault: FaultReport | None,
               dds: DdsReport | None = None, pipeline: PipelineReport | None = None,
               pipeline_main_ms: float | None = None,
               worker_render: ComponentTiming | None = None) -> RunReport:
    return RunReport(
        plan_hash=plan.plan_hash, robot=plan.robot.name, scene=plan.scene,
        options=plan.options, seed=seed, duration_s=duration_s,
        completed=completed, kernel=kernel, detected_objects=detected_report(objects),
        recall=recall_report(objects, recall) if recall is not None else None,
        ground_truth=truth,
        timing=TimingReport(sim_s=sim_s, wall_s=round(wall_s, 4), build_s=round(build_s, 4),
                            rtf=round(sim_s / wall_s, 3) if wall_s > 0 else 0.0,
                            components=dict(timings), pipeline_main_ms=pipeline_main_ms,
                            worker_render=worker_render),
        topics=dict(topics), fault=fault, pipeline=pipeline,
        **({"dds": dds} if dds is not None else {}))


def unmet_goal(report: RunReport) -> str | None:
    """Why a run that completed did not do what it was asked, in one sentence, or None
    when it did: the kernel E-stopped, the grab failed, or the recall found nothing. The
    CLI exits 4 on it (completed but not done); 0 only when every goal was met."""
    from openral_cfg.contracts.report import estop_sentence

    if report.kernel.estop.triggered:
        return f"the kernel E-stopped the robot: {estop_sentence(report.kernel.estop)}"
    if report.grab is not None and not report.grab.success:
        g = report.grab
        # "done" is the task's own view (every phase ran); the referee's first failure
        # then says what went wrong (the object slipped, a forbidden contact).
        cause = g.failures[0] if g.outcome == "done" and g.failures else g.outcome
        return f"the grab of '{g.label}' failed: {cause}"
    if report.recall is not None and not report.recall.found:
        reason = f": {report.recall.reason}" if report.recall.reason else ""
        return f"recall_object('{report.recall.label}') found nothing{reason}"
    return None


def grab_report(monitor: Any, task: Mapping[str, Any] | None,
                kernel: Mapping[str, Any]) -> GrabReport:
    """``report.grab``: the referee's measurement (``monitor``: a GrabMonitor, or a
    MeasuredGrab rebuilt from the simulator process's result) judged with the task's own
    account (``TaskController.grab_state``: phase, outcome, phases, views; None if it left
    none) and the kernel's (``estop``, ``accepted``, ``rejected``, ``grasp_verified_ticks``,
    ``grasp_events`` as (t, reason, track id)). Both runners build it here."""
    phase = task.get("phase") if task else None
    outcome = (str(task.get("outcome", "")) if task and phase in ("done", "aborted")
               else f"still in phase {phase if phase is not None else '?'}")
    phases = tuple(GrabPhase.model_validate(p) for p in (task or {}).get("phases") or ())
    report = monitor.report(outcome, phases, kernel.get("estop") is not None,
                            int(kernel.get("accepted", 0)),
                            {str(k): int(v) for k, v in (kernel.get("rejected") or {}).items()},
                            int(kernel.get("grasp_verified_ticks", 0)),
                            tuple(GrabGraspEvent(t_s=round(float(t), 4), reason=str(reason),
                                                 track_id=int(track))
                                  for t, reason, track in kernel.get("grasp_events") or ()))
    views = tuple(GrabView.model_validate(v) for v in (task or {}).get("views") or ())
    kind = grab_cause_kind(report, phase, (task or {}).get("outcome_kind"))
    return report.model_copy(update={"views": views, "cause_kind": kind})


def grab_cause_kind(report: GrabReport, phase: str | None,
                    abort_kind: str | None) -> GrabCauseKind | None:
    """``grab.cause_kind``: None for a success; else the first that applies of the
    kernel's E-stop, a forbidden contact, the task's own abort kind (task/grab.py sets it
    with its sentence), the task unfinished, the object not held, no object to measure.
    Taken from the structured fields, never from the sentences."""
    if report.success:
        return None
    if report.kernel_estop:
        return "estop"
    if any(not c.allowed for c in report.contacts):
        return "forbidden_contact"
    if phase == "aborted":
        kinds: tuple[str, ...] = typing.get_args(GrabAbortKind)
        if abort_kind not in kinds:
            raise ValueError(f"the grab task aborted with an unknown kind {abort_kind!r}")
        return abort_kind  # type: ignore[return-value]
    if phase != "done":
        return "unfinished"
    if report.rest_height_m is None or report.min_height_last_1s_m is None:
        return "no_object"
    return "not_held"


def kernel_grab_state(kernel: Any) -> dict[str, Any]:
    """What ``grab_report`` reads of a live kernel component (in-process), in the shape a
    DDS kernel process writes in its result file (transport/node.py ``_kernel_state``)."""
    return {"estop": getattr(kernel, "estop", None),
            "accepted": getattr(kernel, "accepted", 0),
            "rejected": dict(getattr(kernel, "rejected", {})),
            "grasp_verified_ticks": getattr(kernel, "grasp_verified_ticks", 0),
            "grasp_events": [(t, e.reason.value, e.track_id)
                             for t, e in getattr(kernel, "grasp_events", ())]}
