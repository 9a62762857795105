"""`openral run --transport dds`: every process of the plan (runtime/node.py) started on
one DDS domain, watched, stopped, and one RunReport assembled from what they wrote.

- The plan is verified first (the same ``verify``); nothing starts on a rejection.
- Domain: ``--domain-id`` or the first free lease (transport/dds.py); configuration:
  the generated loopback one unless CYCLONEDDS_URI is set (each node applies the rule).
- Every process is started by ``ProcessGroup``, which stops each by its pid when the run
  ends, however it ends (success, a fault, Ctrl-C, the wall budget).
- This process joins the domain too, with one reader on ``/clock``, to time start-up
  (start -> first tick) and stepping, and (for tests) to inject a fault at a sim time.
- When a process ends before its run did (killed, crashed), the others go on without it
  (lockstep drops it), the kernel reacts to its stale inputs by sim time, and the run
  ends with exit 3, the report naming the process and what the kernel did.
"""

from __future__ import annotations

import base64
import contextlib
import json
import os
import signal
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from openral_cfg import topics as T
from openral_cfg.compiler.plan import RuntimePlan, plan_to_json
from openral_cfg.contracts.report import (
    ComponentTiming,
    DdsProcessReport,
    DdsReport,
    FaultReport,
    ForeignWriterReport,
    GroundTruthObject,
    RunReport,
)
from openral_cfg.diagnostics import Diagnostic, diag
from openral_cfg.kinds import mujoco_sim as sim_kind
from openral_cfg.kinds import safety_kernel as kernel_kind
from openral_cfg.kinds import world_state as world_state_kind
from openral_cfg.runner.report import (
    ground_truth_report,
    kernel_report,
    plan_topics,
    run_report,
)
from openral_cfg.runner.terminate import last_resort
from openral_cfg.transport.node import EXIT_CLOCK_LOST, EXIT_OK, processes


@dataclass(frozen=True)
class DdsRunSettings:
    robots_dir: Path
    scenes_dir: Path
    duration_s: float = 4.0
    seed: int = 0
    recall: str | None = None
    domain_id: int | None = None  # None: lease a free one
    ack_timeout_s: float = 3.0
    clock_timeout_s: float = 6.0
    match_timeout_s: float = 90.0
    wall_budget_s: float | None = None  # None: start-up + 60 s + 30 x duration
    kill_at: tuple[str, float] | None = None  # (process, sim time): fault injection
    # (process, sim time, wall seconds): SIGSTOP it then, SIGCONT after (fault injection)
    stall_at: tuple[str, float, float] | None = None
    log_dir: Path | None = None  # keep each process's log and result file here
    require_signature: Path | None = None  # --require-signature PUBKEY (trust.py)
    record: Path | None = None  # --record PATH: a rosbag2 bag (MCAP), transport/dds_record.py
    record_topics: tuple[str, ...] = ()  # globs over the plan's topics; () = all
    record_ready_timeout_s: float = 60.0


@dataclass
class DdsRunOutcome:
    exit_code: int
    report: RunReport | None = None
    diagnostics: list[Diagnostic] | None = None
    grab_image: Any = None  # --grab: the object and hand at the end (the simulator's MuJoCo)


def node_argv(kind: str, plan_path: Path, plan: RuntimePlan, domain_id: int,
              settings: DdsRunSettings, result: Path) -> list[str]:
    return [sys.executable, "-m", "openral_cfg.cli", "node", kind, "--plan", str(plan_path),
            "--plan-hash", plan.plan_hash, "--domain-id", str(domain_id),
            "--duration", repr(settings.duration_s), "--seed", str(settings.seed),
            "--robots-dir", str(settings.robots_dir), "--scenes-dir", str(settings.scenes_dir),
            "--result-file", str(result), "--ack-timeout", repr(settings.ack_timeout_s),
            "--clock-timeout", repr(settings.clock_timeout_s),
            "--match-timeout", repr(settings.match_timeout_s),
            # as in-process: every component is the project's own, whatever the plan's
            # `implementation` says for a launch file
            "--project-implementations",
            # --grab: the run ends when the task has (done, or aborted and lingered), as
            # in-process; the task controller's process asks it (transport/lockstep.py)
            *(["--end-with-task"] if plan.options.grab is not None else []),
            *(["--require-signature", str(settings.require_signature)]
              if settings.require_signature is not None else [])]


def run_dds(plan: RuntimePlan, settings: DdsRunSettings, shown: str = "<plan>",
            on_started: Any = None) -> DdsRunOutcome:
    from openral_cfg.compiler.verify import simulator_missing
    from openral_cfg.safety.verification import PlanVerification
    from openral_cfg.transport.dds import lease_domain_id
    from openral_cfg.trust import verify_for_run

    token = verify_for_run(plan, settings.robots_dir, settings.require_signature, shown)
    if not isinstance(token, PlanVerification):
        return DdsRunOutcome(1, diagnostics=token)
    no_sim = simulator_missing(plan, shown)
    if no_sim is not None:
        return DdsRunOutcome(1, diagnostics=[no_sim])
    try:
        lease = lease_domain_id() if settings.domain_id is None else None
    except RuntimeError as exc:  # every automatic id is held by another run
        return DdsRunOutcome(1, diagnostics=[diag("OR546", str(exc), path=shown,
                                                  hint="pass --domain-id N")])
    domain_id = lease.domain_id if lease is not None else int(settings.domain_id or 0)
    recorder = None
    try:
        if settings.record is not None:
            # Forked before this process joins DDS (no Cyclone threads to inherit), and
            # ready (its readers on the domain) before any node starts: every writer of the
            # run then finds the recorder already known when it is created.
            from openral_cfg.transport.dds_record import DdsRecorder
            from openral_cfg.wire.record import RecordError, select_topics

            try:
                recorder = DdsRecorder(plan, settings.record,
                                       select_topics(plan, settings.record_topics), domain_id)
                recorder.wait_ready(settings.record_ready_timeout_s)
            except (RecordError, OSError) as exc:
                return DdsRunOutcome(1, diagnostics=[diag(
                    "OR509", f"cannot record to {settings.record}: {exc}", path=shown,
                    hint="give --record a new folder (rosbag2 writes metadata.yaml and one "
                    ".mcap)")])
        with (last_resort(recorder.kill_now) if recorder is not None
              else contextlib.nullcontext()):
            outcome = _run_started(plan, settings, shown, domain_id, recorder, on_started)
    finally:
        # However the run ended: a bag not closed by now is partial and goes.
        if recorder is not None:
            recorder.abort()
        if lease is not None:
            lease.release()
    if recorder is not None:
        leftovers = [diag("OR526", f"removed {folder}, a partial bag a killed run left beside "
                          f"{settings.record}", path=str(folder))
                     for folder in recorder.leftovers_removed]
        outcome.diagnostics = leftovers + list(outcome.diagnostics or [])
    return outcome


def _run_started(plan: RuntimePlan, settings: DdsRunSettings, shown: str, domain_id: int,
                 recorder: Any, on_started: Any) -> DdsRunOutcome:
    from openral_cfg.transport.dds import DdsTransport
    from openral_cfg.transport.processes import ProcessGroup

    tmp = tempfile.TemporaryDirectory(prefix="openral-dds-")
    work = settings.log_dir or Path(tmp.name)
    work.mkdir(parents=True, exist_ok=True)
    try:
        plan_path = work / "plan.json"
        plan_path.write_text(plan_to_json(plan), encoding="utf-8")
        procs = processes(plan)
        from openral_cfg.transport.lockstep import _CLOCK_READER_QOS, tick_of
        from openral_cfg.transport.node import base_rate

        base_hz = base_rate(plan)
        transport = DdsTransport.on_loopback_unless_configured(domain_id)
        clock = transport.subscriber(T.CLOCK, T.CLOCK_MSG, _CLOCK_READER_QOS)
        env = dict(os.environ)
        env.setdefault("MUJOCO_GL", "egl")
        t_start = time.monotonic()
        first_clock = last_clock = None
        sim_tick = -1
        dead: tuple[str, int, float] | None = None  # (process, returncode, sim time)
        timed_out = False
        # The last resort is entered first so that it is left last: it must still be
        # registered while the group's own orderly stop (up to grace_s) runs, or a
        # watchdog firing then would end the run with the nodes still alive.
        group = ProcessGroup(grace_s=5.0, log_dir=work)
        with last_resort(group.kill_all), group:
            for name, _ in procs:
                group.start(name, node_argv(name, plan_path, plan, domain_id, settings,
                                            work / f"{name}.result.json"), env=env)
            if on_started is not None:
                on_started(group)
            budget = settings.wall_budget_s or (settings.match_timeout_s + 60.0
                                                + 30.0 * settings.duration_s)
            deadline = t_start + budget
            killed = resumed = False
            stopped: float | None = None
            finished: set[str] = set()
            while len(finished) < len(procs):
                for msg in clock.take():
                    tick = tick_of(msg.clock.sec, msg.clock.nanosec, base_hz)
                    now = time.monotonic()
                    if first_clock is None and tick >= 0:
                        first_clock = now
                    last_clock, sim_tick = now, max(sim_tick, tick)
                t_sim = max(sim_tick, 0) / float(base_hz)
                if (settings.kill_at is not None and not killed
                        and t_sim >= settings.kill_at[1] and sim_tick >= 0):
                    group.kill(settings.kill_at[0], signal.SIGKILL)
                    killed = True
                stall = settings.stall_at
                if stall is not None and stopped is None and t_sim >= stall[1] \
                        and sim_tick >= 0:
                    group.kill(stall[0], signal.SIGSTOP)
                    stopped = time.monotonic()
                if stall is not None and stopped is not None and not resumed \
                        and time.monotonic() - stopped >= stall[2]:
                    group.kill(stall[0], signal.SIGCONT)
                    resumed = True
                for ex in group.exited():
                    if ex.name in finished:
                        continue
                    finished.add(ex.name)
                    # A process whose clock stopped (exit 4) is not the culprit: the
                    # simulator is (dead, or stalled: the report tells which).
                    if ex.returncode not in (EXIT_OK, EXIT_CLOCK_LOST) and dead is None:
                        dead = (ex.name, ex.returncode, t_sim)
                if dead is not None and first_clock is None:
                    break  # a process died before tick 0: nothing ran, stop the rest now
                if time.monotonic() > deadline:
                    timed_out = True
                    break
                clock.wait(0.05)
            if stopped is not None and not resumed:  # never leave it stopped
                group.kill(settings.stall_at[0], signal.SIGCONT)  # type: ignore[index]
            # the block's end stops whatever still runs (SIGTERM, then SIGKILL), by pid
        stepping = (last_clock - first_clock) if first_clock and last_clock else 0.0
        startup = (first_clock - t_start) if first_clock else None
        results = {name: _read_json(work / f"{name}.result.json") for name, _ in procs}
        outcome = _assemble(plan, settings, domain_id, procs, results, dead, timed_out,
                            stepping, startup, shown, group_pids=group.pids)
        if plan.options.grab is not None and outcome.report is not None:
            _add_grab(plan, outcome, procs, results, work)
        if recorder is not None and outcome.report is not None:
            _finish_recording(recorder, outcome, results, procs[0][0], shown)
        return outcome
    finally:
        tmp.cleanup()


def _add_grab(plan: RuntimePlan, outcome: DdsRunOutcome, procs: list[tuple[str, Any]],
              results: dict[str, dict[str, Any]], work: Path) -> None:
    """``report.grab``, as in-process: the referee's measurement from the simulator's
    process (its MuJoCo, after every tick), judged with the task's account from the task
    controller's process and the kernel's from the kernel's (runner/report.grab_report).
    A process that left no result leaves its part empty: a grab nobody measured fails."""
    from openral_cfg.kinds import task_controller as controller_kind
    from openral_cfg.runner.report import grab_report
    from openral_cfg.sim.grab_monitor import MeasuredGrab
    from openral_cfg.transport.node import grab_image_file

    assert outcome.report is not None and plan.options.grab is not None
    host = {c.kind: name for name, nodes in procs for c in nodes}
    sim = results.get(host.get(sim_kind.KIND.name, ""), {})
    task = results.get(host.get(controller_kind.KIND.name, ""), {}).get("grab_task")
    kernel = results.get(host.get(kernel_kind.KIND.name, ""), {}).get("kernel") or {}
    measured = sim.get("grab_monitor")
    grab = grab_report(MeasuredGrab(measured or {"label": plan.options.grab}), task, kernel)
    if measured is None:  # the referee's process left nothing: say that, not "no object"
        grab = grab.model_copy(update={"success": False, "failures": tuple(
            "the simulator's process left no measurement (it ended before the run did)"
            if f.startswith("no scene object") else f for f in grab.failures)})
    outcome.report = outcome.report.model_copy(update={"grab": grab})
    image = grab_image_file(work / f"{host.get(sim_kind.KIND.name, '')}.result.json")
    if image.is_file():
        import numpy as np

        with contextlib.suppress(OSError, ValueError):
            outcome.grab_image = np.load(image, allow_pickle=False)


def published_counts(results: dict[str, dict[str, Any]], clock_process: str
                     ) -> dict[str, int]:
    """Samples each topic carried in the run, by the processes' own counts (/tf from
    several processes summed), and /clock: one per tick the simulator stepped."""
    counts: dict[str, int] = {}
    for r in results.values():
        for topic, n in (r.get("published") or {}).items():
            counts[topic] = counts.get(topic, 0) + int(n)
    sim = results.get(clock_process)
    if sim:
        counts[T.CLOCK] = int(sim.get("ticks", 0))
    return counts


def _finish_recording(recorder: Any, outcome: DdsRunOutcome, results: dict[str, dict[str, Any]],
                      clock_process: str, shown: str) -> None:
    """Close the bag (a run that faulted keeps its bag: complete up to the fault) and put
    it in the report; a bag holding fewer samples than were published says so (OR548)."""
    from openral_cfg.contracts.report import RecordingReport

    expected = published_counts(results, clock_process)
    recorder.expect(expected)
    found = list(outcome.diagnostics or [])
    try:
        recording = recorder.close()
    except (OSError, RuntimeError) as exc:  # RecordError is a RuntimeError
        recorder.abort()
        outcome.exit_code = outcome.exit_code or 1
        found.append(diag("OR509", f"cannot finish the bag: {exc}", path=shown))
        outcome.diagnostics = found
        return
    missing = {t: n - recording.counts.get(t, 0) for t, n in sorted(expected.items())
               if t in recording.counts and recording.counts.get(t, 0) < n}
    if missing:
        found.append(diag("OR548", "the bag misses samples the run published: " + ", ".join(
            f"{t} {n}" for t, n in missing.items()), path=str(recording.path),
            hint="the recorder's process lost them (CPU starvation with best-effort "
            "sensor topics); the counts in report.recording are what the bag holds"))
    assert outcome.report is not None
    outcome.report = outcome.report.model_copy(update={"recording": RecordingReport(
        path=str(recording.path), size_bytes=recording.size_bytes,
        messages=recording.counts, types=recording.types)})
    outcome.diagnostics = found


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def _signal_name(code: int) -> str:
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exited with {code}"


def _assemble(plan: RuntimePlan, settings: DdsRunSettings, domain_id: int,
              procs: list[tuple[str, Any]], results: dict[str, dict[str, Any]],
              dead: tuple[str, int, float] | None, timed_out: bool, stepping: float,
              startup: float | None, shown: str, group_pids: dict[str, int]
              ) -> DdsRunOutcome:
    from openral_cfg.contracts.messages import WorldObjects
    from openral_cfg.transport.dds import default_typestore
    from openral_cfg.wire import convert as wire

    kernel_name = next(n for n, nodes in procs
                       if any(c.kind == kernel_kind.KIND.name for c in nodes))
    k = results.get(kernel_name, {}).get("kernel") or {}
    estop = k.get("estop")
    if not k:  # the kernel left no result (killed): count what the simulator got from it
        out_topic = plan.component(kernel_kind.KIND.name).params["command_out_topic"]  # type: ignore[union-attr]
        k = {"accepted": int((results.get(sim_kind.KIND.name, {}).get("received") or {})
                             .get(out_topic, 0))}
    kernel = kernel_report(plan, {**k, "estop": estop})
    objects: tuple[Any, ...] = ()
    ws = plan.component(world_state_kind.KIND.name)
    if ws is not None:
        topic = ws.params["objects_topic"]
        for r in results.values():
            item = r.get("latest", {}).get(topic)
            if item:
                ros = default_typestore().deserialize_cdr(base64.b64decode(item["cdr"]),
                                                          item["type"])
                msg = wire.decode(item["type"], ros, wire.wire_context(plan).of(topic))
                if isinstance(msg, WorldObjects):
                    objects = msg.objects
    truth = _truth(results, objects)
    timings: dict[str, ComponentTiming] = {}
    counts: dict[str, int] = {}
    sim_time = 0.0
    for name, _ in procs:
        r = results.get(name, {})
        for cname, t in (r.get("timings") or {}).items():
            calls, total = int(t["calls"]), float(t["total_ms"])
            timings[cname] = ComponentTiming(calls=calls, total_ms=round(total, 3),
                                             mean_ms=round(total / calls, 4) if calls else 0.0)
        for topic, n in (r.get("published") or {}).items():
            counts[topic] = counts.get(topic, 0) + int(n)
        if name == procs[0][0]:
            sim_time = float(r.get("sim_time", 0.0))
    topics = {t: counts.get(t, 0) for t in plan_topics(plan)}
    from openral_cfg.transport.node import base_rate

    stalled = None if dead is not None else stalled_process(procs, results, base_rate(plan))
    foreign = foreign_writers(procs, results)
    reaction = kernel_reaction(plan, results, kernel_name, dead,
                               stalled[0] if stalled else None, foreign)
    fault = None
    found: list[Diagnostic] = []
    if dead is not None:
        name, code, t_dead = dead
        message = f"process {name} {_signal_name(code)} at t~{t_dead:.2f} s; {reaction}"
        fault = FaultReport(component=name, phase="process", sim_time=round(t_dead, 3),
                            message=message)
        found.append(diag("OR544", message, path=shown))
    elif stalled is not None:
        name, t_stall, how = stalled
        message = f"process {name} stalled at t~{t_stall:.2f} s ({how}); {reaction}"
        fault = FaultReport(component=name, phase="process", sim_time=round(t_stall, 3),
                            message=message)
        found.append(diag("OR544", message, path=shown,
                          hint="a process of the run stopped answering (stopped, swapped "
                          "out, hung in a step); the run does not trust what follows"))
    elif timed_out:
        fault = FaultReport(component="(run)", phase="timeout", sim_time=sim_time,
                            message="the DDS run exceeded its wall-clock budget")
        found.append(diag("OR545", fault.message, path=shown))
    for topic, fws in _by_topic(foreign):
        first = fws[0]
        who = (f"a writer outside the plan ({first.guid})" if len(fws) == 1 else
               f"{len(fws)} writers outside the plan (the first {first.guid})")
        message = (f"{who} wrote on {topic}, a single-publisher topic, first at "
                   f"t={first.first_seen_sim_time:.2f} s: "
                   f"{sum(f.samples_dropped for f in fws)} samples dropped, {topic} held by "
                   f"{', '.join(sorted({p for f in fws for p in f.seen_by}))} from then on")
        if fault is None:
            fault = FaultReport(component=first.seen_by[0], phase="foreign_writer",
                                sim_time=first.first_seen_sim_time, message=message)
        found.append(diag("OR547", message, path=shown,
                          hint="another process on this DDS domain publishes on the run's "
                          "topics; see docs/ros2.md (domain ids, DDS Security)"))
    unmatched = sorted({t for r in results.values() for t in r.get("unmatched", [])})
    if unmatched and not found:
        found.append(diag("OR542", f"never matched: {', '.join(unmatched)}", path=shown))
    dds = DdsReport(
        domain_id=domain_id, startup_s=None if startup is None else round(startup, 3),
        died=dead[0] if dead else None, stalled=stalled[0] if stalled else None,
        kernel_reaction=reaction, foreign_writers=tuple(foreign),
        processes=tuple(DdsProcessReport(
            name=name, components=tuple(c.name for c in nodes), pid=group_pids.get(name, 0),
            end=str(results.get(name, {}).get("end", "no result")),
            ticks=int(results.get(name, {}).get("ticks", 0)),
            sim_time=float(results.get(name, {}).get("sim_time", 0.0)),
            dead_peers=tuple(sorted(results.get(name, {}).get("dead_peers", {}))))
            for name, nodes in procs))
    report = run_report(
        plan, seed=settings.seed, duration_s=settings.duration_s, recall=settings.recall,
        completed=fault is None and not found, kernel=kernel, objects=objects, truth=truth,
        sim_s=sim_time, wall_s=stepping, build_s=startup or 0.0, timings=timings,
        topics=topics, fault=fault, dds=dds)
    return DdsRunOutcome(3 if found else 0, report, found)


def _truth(results: dict[str, dict[str, Any]], objects: tuple[Any, ...]
           ) -> tuple[GroundTruthObject, ...]:
    truth: dict[str, list[float]] = {}
    for r in results.values():
        truth.update(r.get("ground_truth") or {})
    return ground_truth_report(sorted(truth.items()), objects)


def stalled_process(procs: list[tuple[str, Any]], results: dict[str, dict[str, Any]],
                    base_hz: Any) -> tuple[str, float, str] | None:
    """The process that stalled while alive, if one did: (name, sim time, how).

    A process waits for the producers of what it reads (and the simulator for the loop
    that feeds its commands, and within its lead for everyone: transport/lockstep.py), so
    when one stalls, those that read it stall behind it and may be dropped at the same
    tick: the culprit is the earliest dropped, in tick and then plan order. A clock that
    stood still while nobody was dropped is the simulator's own stall.

    A peer dropped at a tick whose clock it never had is not a culprit either: it saw the
    clock stand still before that tick (its own ``clock_stall``), so it was waiting for the
    simulator. A simulator stopped while sending a /clock sample reaches some readers and
    not others; a reader that got the tick then drops one that did not."""
    order = [n for n, _ in procs]
    dropped = []
    for by, r in results.items():
        for peer, tick in (r.get("dead_peers") or {}).items():
            if peer not in order or tick is None:
                continue
            waited = (results.get(peer) or {}).get("clock_stall")
            if waited and int(waited[0]) < int(tick):
                continue  # it had only ticks before this one: the clock stood still for it
            dropped.append((int(tick), order.index(peer), peer, by))
    if dropped:
        tick, _, peer, by = min(dropped)
        return peer, max(tick, 0) / float(base_hz), f"dropped from the lockstep by {by}"
    stalls = [(int(r["clock_stall"][0]), float(r["clock_stall"][1]), n)
              for n, r in results.items() if r.get("clock_stall")]
    lost = [n for n, r in results.items() if r.get("end") == "clock_lost"]
    if stalls:
        tick, gap, by = min(stalls)
        return order[0], tick / float(base_hz), f"the clock stood still {gap:.1f} s, seen by {by}"
    if lost:
        t = max(float(results[n].get("sim_time", 0.0)) for n in lost)
        return order[0], t, f"the clock stopped for {', '.join(lost)}"
    return None


def foreign_writers(procs: list[tuple[str, Any]], results: dict[str, dict[str, Any]]
                    ) -> list[ForeignWriterReport]:
    """Every foreign writer any process saw, once per (topic, GUID)."""
    seen: dict[tuple[str, str], dict[str, Any]] = {}
    for name, _ in procs:
        for fw in results.get(name, {}).get("foreign_writers") or []:
            if not isinstance(fw, dict):
                continue
            e = seen.setdefault((str(fw["topic"]), str(fw["guid"])),
                                {"t": float(fw["first_seen_t"]), "n": 0, "by": []})
            e["t"] = min(e["t"], float(fw["first_seen_t"]))
            e["n"] = max(e["n"], int(fw["dropped"]))
            e["by"].append(name)
    return [ForeignWriterReport(topic=topic, guid=guid, first_seen_sim_time=round(e["t"], 3),
                                samples_dropped=e["n"], seen_by=tuple(e["by"]))
            for (topic, guid), e in sorted(seen.items(), key=lambda kv: (kv[1]["t"], kv[0]))]


def _by_topic(foreign: list[ForeignWriterReport]
              ) -> list[tuple[str, list[ForeignWriterReport]]]:
    out: dict[str, list[ForeignWriterReport]] = {}
    for fw in foreign:  # already in first-seen order
        out.setdefault(fw.topic, []).append(fw)
    return list(out.items())


def kernel_reaction(plan: RuntimePlan, results: dict[str, dict[str, Any]], kernel: str,
                    dead: tuple[str, int, float] | None, stalled: str | None = None,
                    foreign: list[ForeignWriterReport] | None = None) -> str:
    """What the kernel (and the simulator it feeds) did, in words, from their results."""
    kp = plan.component(kernel_kind.KIND.name)
    sim = plan.component(sim_kind.KIND.name)
    out_topic = kp.params["command_out_topic"] if kp else ""
    k = results.get(kernel, {})
    sim_r = results.get(sim_kind.KIND.name, {})
    last_fwd = (k.get("last_published_t") or {}).get(out_topic)
    last_cmd = (sim_r.get("last_received_t") or {}).get(out_topic) if sim else None
    parts = []
    if dead is not None and dead[0] == kernel:
        parts.append("the kernel is gone: nothing forwards commands")
    if stalled == kernel:
        parts.append("the kernel stalled: it forwarded nothing while stopped, and the "
                     "simulator stopped waiting for it")
    elif stalled is not None and sim is not None and stalled == "mujoco_sim":
        parts.append("the simulator stalled: nothing stepped or moved while it was stopped")
    elif stalled is not None:
        parts.append(f"{stalled} stalled: the others stopped waiting for it, the kernel "
                     "judges its inputs by their age")
    for topic, fws in _by_topic(foreign or []):
        parts.append(f"{len(fws)} foreign writer{'s' if len(fws) > 1 else ''} on {topic} "
                     f"from t={fws[0].first_seen_sim_time:.2f} s: "
                     f"{sum(f.samples_dropped for f in fws)} samples dropped, {topic} held")
    kstate = k.get("kernel") or {}
    if kstate.get("estop"):
        es = kstate["estop"]
        parts.append(f"kernel E-stopped at t={es.get('sim_time', 0):.2f} s "
                     f"({es.get('reason') or es.get('kind')}: {es.get('detail', '')})")
    rejected = kstate.get("rejected") or {}
    if rejected:
        parts.append("kernel rejected " + ", ".join(f"{n} x{c}" for c, n in
                                                    sorted((v, r) for r, v in rejected.items())))
    if last_fwd is not None:
        parts.append(f"kernel forwarded {kstate.get('accepted', 0)} commands, the last at "
                     f"t={last_fwd:.2f} s")
    elif k:
        parts.append("kernel forwarded no command")
    if sim is not None:
        if sim_r.get("end") in (None, "no result") or (dead is not None
                                                       and dead[0] == sim_kind.KIND.name):
            parts.append("the simulator is gone: nothing moves")
        else:
            held = "never received a command" if last_cmd is None else \
                f"last command at t={last_cmd:.2f} s"
            parts.append(f"simulator ran to t={float(sim_r.get('sim_time', 0)):.2f} s, {held}, "
                         "holding its last target after it")
    return "; ".join(parts)
