"""`openral node KIND`: one process of a DDS run (one component, or the simulator with its
sensor bridge, which renders the simulator's MjData and so lives in its process).

Order, as in-process and for the same reason: the plan is verified by the very function
`openral run` uses (``compiler.verify.verify``: hash, posture, wiring, topic table) before
anything is built; the kernel starts only with the token that verification issued.
The components are built by the same registry with the same ports; only the bus under
the ports is DDS (``transport/dds_bus.py``). Pacing is ``transport/lockstep.py``: a
process steps a tick once the producers of what it reads have, and runs ahead of the
others.

The process ends by itself: after the last tick (0), when its clock stops (4), when a
component faults (3), or on SIGTERM (the run stopping it; 143). In every case it writes
its result file (what the run's report is assembled from) before it exits.

``--grab`` (issue 20): the simulator's process runs the grab's referee
(``sim.grab_monitor.GrabMonitor``) on its own MjData after every tick, exactly as the
in-process run does after every tick, and writes what it measured to its result file;
the task controller's process writes the task's phases, outcome and views to its own,
and, with ``--end-with-task``, ends the run when the task has finished (lockstep.py: a
final acknowledgement): after ``done``, or ABORT_LINGER_S after ``aborted``.
"""

from __future__ import annotations

import base64
import contextlib
import json
import os
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

from openral_cfg import topics as T
from openral_cfg.atomic import write_bytes_atomically
from openral_cfg.compiler.plan import ComponentNode, RuntimePlan
from openral_cfg.diagnostics import Diagnostic, diag
from openral_cfg.kinds import HOSTED_BY
from openral_cfg.kinds import mujoco_sim as sim_kind
from openral_cfg.kinds import safety_kernel as kernel_kind
from openral_cfg.kinds import task_controller as controller_kind
from openral_cfg.kinds import world_state as world_state_kind

SIM_KIND = sim_kind.KIND.name
PAIRED = HOSTED_BY  # kind -> the kind whose process hosts it
EXIT_OK, EXIT_REJECTED, EXIT_FAULT, EXIT_CLOCK_LOST, EXIT_TERMINATED = 0, 1, 3, 4, 143


@dataclass(frozen=True)
class NodeSettings:
    robots_dir: Path
    scenes_dir: Path
    domain_id: int
    duration_s: float | None = 4.0  # None: until stopped (a launched robot stack)
    seed: int = 0
    result_file: Path | None = None
    # Run every component with the project's code (what `openral run` does), or leave
    # those the launch file starts as real ROS 2 packages to them (the default).
    project_implementations: bool = False
    match_timeout_s: float = 60.0
    ack_timeout_s: float = 3.0
    clock_timeout_s: float = 6.0
    # --require-signature PUBKEY: the plan must be signed by this key (trust.py).
    require_signature: Path | None = None
    # --end-with-task: a grab task that finished ends the run (`openral run --grab`, as
    # in-process: TaskController.run_may_end); a launched stack runs on (the default).
    end_with_task: bool = False


def external_components(plan: RuntimePlan) -> frozenset[str]:
    """Components the launch file starts as a real ROS 2 package (octomap_server with
    ``implementation: ros2``): not an `openral node`, so not part of the lockstep."""
    from openral_cfg.kinds.octomap_server import uses_ros2_octomap

    return frozenset(c.name for c in plan.components if uses_ros2_octomap(c))


def processes(plan: RuntimePlan, external: frozenset[str] = frozenset()
              ) -> list[tuple[str, tuple[ComponentNode, ...]]]:
    """The processes of a DDS run in plan order: (name = the host kind, its components),
    leaving out ``external`` components (run by someone else)."""
    out: dict[str, list[ComponentNode]] = {}
    for node in plan.components:
        if node.name in external:
            continue
        out.setdefault(PAIRED.get(node.kind, node.kind), []).append(node)
    return [(name, tuple(nodes)) for name, nodes in out.items()]


def base_rate(plan: RuntimePlan) -> Fraction:
    from openral_cfg.runtime.executor import _fraction

    return max(_fraction(float(n.params["rate_hz"])) for n in plan.components)


def schedule(plan: RuntimePlan, procs: list[tuple[str, tuple[ComponentNode, ...]]]) -> Any:
    """The lockstep's schedule of these processes (``transport/lockstep.Schedule``): their
    rates, and the wiring between them, from the plan: who publishes what another reads,
    how many samples a tick, and how many the reader's DDS history keeps."""
    from openral_cfg.runtime.executor import _fraction
    from openral_cfg.transport.dds import reader_depth
    from openral_cfg.transport.lockstep import Edge, Schedule

    types = {t.name: t.msg_type for t in plan.topics}
    edges: dict[tuple[str, str, str], Edge] = {}
    for reader, nodes in procs:
        for topic in sorted({t for n in nodes for t in n.subscribes}):
            for writer, wnodes in procs:
                per_tick = sum(topic in n.publishes for n in wnodes)
                if writer != reader and per_tick:
                    edges[(topic, writer, reader)] = Edge(
                        topic, writer, reader, per_tick, reader_depth(topic, types[topic]))
    rates = {n: tuple(_fraction(float(c.params["rate_hz"])) for c in nodes)
             for n, nodes in procs}
    enders = tuple(n for n, nodes in procs
                   if any(c.kind == controller_kind.KIND.name for c in nodes))
    return Schedule([n for n, _ in procs], rates, base_rate(plan), list(edges.values()),
                    enders)


def last_tick(duration_s: float, base_hz: Fraction) -> int:
    return round(Fraction(duration_s) * base_hz)


class _Terminated(Exception):
    pass


def _on_sigterm(signum: int, frame: Any) -> None:
    raise _Terminated()


def _external(plan: RuntimePlan, settings: NodeSettings) -> frozenset[str]:
    return frozenset() if settings.project_implementations else external_components(plan)


def node_problem(plan: RuntimePlan, kind: str, shown: str,
                 external: frozenset[str] = frozenset()) -> Diagnostic | None:
    names = [name for name, _ in processes(plan, external)]
    if kind in PAIRED and PAIRED[kind] in names:
        return diag("OR541", f"{kind} runs inside the {PAIRED[kind]} process (it renders "
                    "that process's MuJoCo world); it is not a process of its own",
                    path=shown, hint=f"start `openral node {PAIRED[kind]}`")
    if kind not in names:
        return diag("OR540", f"the plan has no component of kind {kind} (its processes: "
                    f"{', '.join(names)})", path=shown,
                    hint="pick a kind from the plan (`openral plan --format summary`)")
    return None


def run_node(plan: RuntimePlan, kind: str, settings: NodeSettings,
             shown: str = "<plan>") -> tuple[int, list[Diagnostic]]:
    from openral_cfg.compiler.verify import simulator_missing
    from openral_cfg.safety.verification import PlanVerification
    from openral_cfg.trust import verify_for_run

    # The kernel's model is re-derived from the robot description (or the plan's
    # signature checked) in every process, not only by whoever started it.
    token = verify_for_run(plan, settings.robots_dir, settings.require_signature, shown)
    if not isinstance(token, PlanVerification):
        return EXIT_REJECTED, token
    problem = (node_problem(plan, kind, shown, _external(plan, settings))
               or simulator_missing(plan, shown))
    if problem is not None:
        return EXIT_REJECTED, [problem]
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        return _Node(plan, kind, settings, token, shown).run()
    finally:
        signal.signal(signal.SIGTERM, previous)


class _Node:
    def __init__(self, plan: RuntimePlan, kind: str, settings: NodeSettings, token: Any,
                 shown: str) -> None:
        self.plan, self.kind, self.settings, self.token, self.shown = (
            plan, kind, settings, token, shown)
        procs = processes(plan, _external(plan, settings))
        names = [n for n, _ in procs]
        self.nodes = dict(procs)[kind]
        self.index = names.index(kind)
        self.base_hz = base_rate(plan)
        from openral_cfg.runtime.executor import _fraction

        rates = {n: tuple(_fraction(float(c.params["rate_hz"])) for c in nodes)
                 for n, nodes in procs}
        self.rates = rates[kind]
        self.schedule = schedule(plan, procs)
        self.last = (None if settings.duration_s is None
                     else last_tick(settings.duration_s, self.base_hz))
        self.is_clock = kind == SIM_KIND
        self.result: dict[str, Any] = {
            "process": kind, "pid": os.getpid(), "components": [n.name for n in self.nodes],
            "end": "starting", "ticks": 0, "last_tick": None, "sim_time": 0.0,
            "dead_peers": {}, "unmatched": [], "fault": None,
        }
        self._t = 0.0
        self._monitor: Any = None  # --grab, the simulator's process: the referee
        self._last_pub: dict[str, float] = {}
        self._last_recv: dict[str, float] = {}
        self._foreign_said = 0

    def run(self) -> tuple[int, list[Diagnostic]]:
        code, found = EXIT_FAULT, []
        ex = bus = None
        try:
            code, found, ex, bus = self._run()
        except _Terminated:
            self.result["end"] = "terminated"
            code = EXIT_TERMINATED
        except KeyboardInterrupt:
            self.result["end"] = "interrupted"
            code = EXIT_TERMINATED
        finally:
            # Report first (the world's ground truth is read from it), then close;
            # neither may raise here.
            self._write_result(ex, bus)
            with _suppress():
                if ex is not None:
                    ex.close()
        return code, found

    def _run(self) -> tuple[int, list[Diagnostic], Any, Any]:
        from openral_cfg.runtime import executor as executor_mod
        from openral_cfg.runtime.component import RuntimeContext
        from openral_cfg.transport.dds import DdsTransport, wait_matched
        from openral_cfg.transport.dds_bus import DdsBus
        from openral_cfg.transport.lockstep import Lockstep

        s = self.settings
        transport = DdsTransport.on_loopback_unless_configured(s.domain_id)
        bus = DdsBus(transport, self.plan)
        bus.clock = lambda: self._t  # each sample's source timestamp: its tick's sim time
        bus.add_tap(self._published)
        ctx = RuntimeContext(bus=bus, seed=s.seed, robots_dir=s.robots_dir,
                             scenes_dir=s.scenes_dir, plan_hash=self.plan.plan_hash,
                             verification=self.token)
        self.ctx = ctx
        sub_plan = self.plan.model_copy(update={"components": self.nodes})
        try:
            ex = executor_mod.build(sub_plan, ctx)
        except executor_mod.BuildError as exc:
            self.result["end"] = "fault"
            self.result["fault"] = str(exc)
            code = exc.code or "OR504"
            return (EXIT_REJECTED if exc.code else EXIT_FAULT), [diag(code, str(exc),
                                                                     path=self.shown)], None, bus
        for node in self.nodes:  # writers exist before the run, so readers can match them
            for topic in node.publishes:
                bus.open_writer(topic)
        lock = Lockstep(transport, self.kind, self.schedule, s.ack_timeout_s,
                        s.clock_timeout_s)
        # what the schedule's bound on every reader's history assumes of this process
        bus.per_tick = {e.topic: e.per_tick for e in self.schedule.edges
                        if e.writer == self.kind and e.depth is not None}
        self._lock = lock
        unmatched = wait_matched([*bus.readers(), *lock.endpoints()], s.match_timeout_s)
        transport.announce(self.kind)
        if unmatched:
            self.result["end"] = "not_matched"
            self.result["unmatched"] = sorted(set(unmatched))
            return EXIT_FAULT, [diag("OR542", f"{self.kind}: no publisher matched "
                                     f"{', '.join(sorted(set(unmatched)))} within "
                                     f"{s.match_timeout_s:g} s", path=self.shown,
                                     hint="is every process of the plan running on this "
                                     "domain?")], ex, bus
        if self.is_clock:
            lock.wait_peers(-1, s.match_timeout_s)  # everyone ready before tick 0
            missing = sorted(lock.dead_peers())
            if missing:
                self.result["end"] = "not_matched"
                self.result["unmatched"] = missing
                return EXIT_FAULT, [diag("OR542", f"processes never ready: "
                                         f"{', '.join(missing)}", path=self.shown)], ex, bus
        bus.seal()  # every reader matched, everyone ready: pin the writers matched now
        lock.seal()
        fault = ex.start()
        if fault is None:
            self._monitor = self._grab_monitor(ctx)
        if fault is None and not self.is_clock:
            lock.publish(-1)
        self.result["end"] = "running"
        self.result["started_wall"] = time.time()
        self.result["stepping_cpu_from"] = time.process_time()
        if fault is None:
            fault = self._loop(ex, bus, lock)
        self.result["dead_peers"] = lock.dead_peers()
        if fault is not None:
            from openral_cfg.safety.verification import KernelRefused

            self.result["end"] = "fault"
            self.result["fault"] = str(fault)
            if isinstance(fault.exception, KernelRefused):  # as `openral run`: rejected
                return EXIT_REJECTED, [diag(fault.exception.code, str(fault.exception),
                                            path=self.shown)], ex, bus
            return EXIT_FAULT, [diag("OR504", str(fault), path=self.shown)], ex, bus
        if self.result["end"] == "clock_lost":
            return EXIT_CLOCK_LOST, [], ex, bus
        if self.result["end"] == "orphaned":
            return EXIT_TERMINATED, [], ex, bus
        self.result["end"] = "completed"
        return EXIT_OK, [], ex, bus

    def _loop(self, ex: Any, bus: Any, lock: Any) -> Any:
        return (self._clock_loop if self.is_clock else self._node_loop)(ex, bus, lock)

    def _clock_loop(self, ex: Any, bus: Any, lock: Any) -> Any:
        """The simulator: tick after tick, each once ``Schedule.needs`` is met."""
        tick = -1
        parent = os.getppid()
        while self.last is None or tick < self.last:
            # Whoever started this process (openral run, ros2 launch) is gone: it can no
            # longer stop us by pid, so end here rather than run on unobserved.
            if os.getppid() != parent:
                self.result["end"] = "orphaned"
                return None
            tick += 1
            if tick > 0:
                # (its input is the kernel's, which cannot be ahead of it: taken at the
                # step, as a foreign writer's first sample is judged then)
                lock.wait_needs(tick)
                asked = lock.end_asked()
                if asked is not None and asked <= tick - 1:
                    # a process asked the run to end after a tick everyone needed has
                    # done (its final acknowledgement): step nothing more, and say so
                    lock.announce_end(tick - 1)
                    self.last = tick - 1
                    self.result["ended_early_at"] = float((tick - 1) / self.base_hz)
                    break
            # how far ahead of each process the simulator steps (the report: run-ahead)
            lead = self.result.setdefault("lead_max", {})
            for p in lock.peers.values():
                if p.alive and p.tick is not None and p.tick >= 0:
                    lead[p.name] = max(lead.get(p.name, 0), tick - p.tick)
            fault = self._step(ex, bus, lock, tick)
            if fault is not None:
                return fault
        if self.last is not None:
            lock.wait_peers(self.last)  # everyone finished the last tick (bounded)
        return None

    def _node_loop(self, ex: Any, bus: Any, lock: Any) -> Any:
        """Any other process: from one tick it steps on to the next (lockstep.py), taking
        its input and acknowledging its progress while it waits."""
        sched = self.schedule
        parent = os.getppid()

        def on_pass(before: int) -> Callable[[], None]:
            def take() -> None:
                bus.take(self._t)
                self._said_foreign(bus)
                lock.progress(before)
            return take

        done = -1  # the last tick this process stepped on or acknowledged (READY first)
        first = True
        while True:
            if os.getppid() != parent:  # as the simulator's loop
                self.result["end"] = "orphaned"
                return None
            if lock.end_tick is not None:  # the run ends after that tick
                self.last = lock.end_tick if self.last is None else min(self.last,
                                                                        lock.end_tick)
            done = max(done, lock.acked if lock.acked is not None else -1)
            if self.last is not None and done >= self.last:
                if lock.end_tick is not None and done >= lock.end_tick:
                    self.result["ended_early_at"] = float(lock.end_tick / self.base_hz)
                return None
            tick = sched.next_due(self.kind, done)
            steps = self.last is None or tick <= self.last
            if not steps:
                tick = self.last  # nothing due up to the last tick: acknowledge it
            # The first tick waits as long as start-up may take (the simulator starts
            # only when every process is ready); later ones the clock timeout.
            got = lock.wait_clock(tick, self.settings.match_timeout_s if first else None,
                                  on_pass(tick))
            first = False
            if not got:
                if lock.end_tick is not None:
                    continue  # the run ends before that tick: acknowledged up to its end
                self.result["end"] = "clock_lost"
                return None
            needs = None if steps else sched.inputs(self.kind, tick)
            lock.wait_needs(tick, on_pass=on_pass(tick), needs=needs)
            if not steps:
                lock.publish(tick)
                continue
            fault = self._step(ex, bus, lock, tick)
            if fault is not None:
                return fault

    def _step(self, ex: Any, bus: Any, lock: Any, tick: int) -> Any:
        """Step ``tick`` on the input stamped up to it, then acknowledge it."""
        self._t = float(tick / self.base_hz)
        self._pump(bus)
        bus.new_tick()
        t0 = time.monotonic()
        ex.step_at(tick, self.base_hz)
        self.result["work_s"] = self.result.get("work_s", 0.0) + time.monotonic() - t0
        if ex.fault is not None:
            return ex.fault
        if self._monitor is not None:  # the grab's referee: after every tick, as in-process
            self._monitor.tick(self._t)
        end = self._task_end(ex, tick)
        if end is not None:
            self.last = end if self.last is None else min(self.last, end)
            self.result["ended_early_at"] = float(end / self.base_hz)
        lock.publish(tick, final=end is not None)
        self.result["ticks"] += 1
        self.result["last_tick"] = tick
        self.result["sim_time"] = self._t
        return None

    def _task_end(self, ex: Any, tick: int) -> int | None:
        """With --end-with-task: the tick after which the run ends, asked now (None: not
        now). The in-process rule (TaskController.run_may_end) at every base tick from
        this one up to the next one this process steps on: the earliest where it holds.
        Asked at a tick this process steps on, so its final acknowledgement covers it."""
        if not self.settings.end_with_task:
            return None
        from openral_cfg.components.task_controller import TaskController
        from openral_cfg.transport.lockstep import due

        controllers = [c for c in ex.components if isinstance(c, TaskController)]
        if not any(c.finished for c in controllers):
            return None
        k = tick
        while self.last is None or k <= self.last:
            t = float(k / self.base_hz)
            if any(c.run_may_end(t) for c in controllers):
                return k
            k += 1
            if due(self.rates, self.base_hz, k):
                return None  # asked then, at the tick it steps on
        return None

    def _grab_monitor(self, ctx: Any) -> Any:
        """--grab: the referee, in the process that holds MjData (the simulator's), made
        after start() as in-process (the object's rest height is read then)."""
        sim = self.plan.component(SIM_KIND)
        label = self.plan.options.grab
        if (not self.is_clock or label is None or sim is None or ctx.sim.world is None
                or self.plan.component(controller_kind.KIND.name) is None):
            return None
        from openral_cfg.kinds.mujoco_sim import MujocoSimParams
        from openral_cfg.sim.grab_monitor import GrabMonitor

        return GrabMonitor(ctx.sim.world, sim.typed(MujocoSimParams), label)

    def _pump(self, bus: Any) -> None:
        before = bus.received
        bus.pump(self._t, upto=self._t)  # what was written up to this tick, no later
        self._said_foreign(bus)
        for topic, n in bus.received.items():
            if n != before.get(topic, 0):
                self._last_recv[topic] = self._t

    def _said_foreign(self, bus: Any) -> None:
        """Each foreign writer the bus found since the last call, said at once in the
        process's log."""
        known = self._foreign_said
        if len(bus.pins.foreign) != known:
            for fw in bus.foreign_writers[known:]:
                print(f"openral node {self.kind}: foreign writer on {fw['topic']} "
                      f"({fw['guid']}) at t={self._t:.3f} s: its samples dropped, the topic "
                      "held", file=sys.stderr, flush=True)
            self._foreign_said = len(bus.pins.foreign)

    def _published(self, topic: str, msg: Any) -> None:
        self._last_pub[topic] = self._t

    def _write_result(self, ex: Any, bus: Any) -> None:
        from openral_cfg.wire import convert as wire

        r = self.result
        lock = getattr(self, "_lock", None)
        if lock is not None:  # however the process ends: whom it dropped, a stopped clock
            r["dead_peers"] = lock.dead_peers()
            r["clock_stall"] = lock.clock_stall
            r["wait_s"] = round(lock.waited_s, 4)  # blocked in the lockstep's waits
            r["waited_for_s"] = {n: round(v, 4) for n, v in sorted(lock.blocked_by.items())}
            r["lockstep_passes"], r["lockstep_sent"] = lock.passes, lock.sent
        with _suppress():  # CPU of this process (all its threads: the renderer's too)
            import resource

            ru = resource.getrusage(resource.RUSAGE_SELF)
            r["cpu_s"] = round(ru.ru_utime + ru.ru_stime, 3)
            if "stepping_cpu_from" in r:  # of it, while stepping
                r["stepping_cpu_s"] = round(time.process_time()
                                            - r.pop("stepping_cpu_from"), 3)
        r["last_published_t"] = dict(sorted(self._last_pub.items()))
        r["last_received_t"] = dict(sorted(self._last_recv.items()))
        if bus is not None:
            r["published"] = dict(sorted(bus.published.items()))
            r["received"] = dict(sorted(bus.received.items()))
            r["foreign_writers"] = bus.foreign_writers + (
                lock.pins.report() if lock is not None else [])
            js = bus.latest(T.JOINT_STATES) if T.JOINT_STATES in self._last_pub else None
            if js is not None:  # where the simulator left the robot
                r["final_joint_positions"] = {n: float(v) for n, v in
                                              zip(js.names, js.positions, strict=True)}
            latest: dict[str, Any] = {}
            keep = _report_topics(self.plan)
            for node in self.nodes:
                for topic in node.publishes:
                    msg = bus.latest(topic)
                    if topic in keep and msg is not None:
                        with _suppress():
                            msg_type, ros = wire.encode(msg, bus._wire.of(topic))
                            latest[topic] = {"type": msg_type, "cdr": base64.b64encode(
                                bus.transport.types.store.serialize_cdr(ros, msg_type)
                            ).decode("ascii")}
            r["latest"] = latest
        if ex is not None:
            r["timings"] = {name: {"calls": t.calls, "total_ms": t.total_ms}
                            for name, t in ex.timings.items()}
            for c in ex.components:
                if c.node.kind == kernel_kind.KIND.name:
                    r["kernel"] = _kernel_state(c)
                if c.node.kind == controller_kind.KIND.name:
                    with _suppress():
                        state = c.grab_state()  # type: ignore[attr-defined]
                        if state is not None:
                            r["grab_task"] = state
            if self._monitor is not None:
                with _suppress():
                    r["grab_monitor"] = self._monitor.measured()
                if r.get("end") == "completed" and self.settings.result_file is not None:
                    with _suppress():  # the picture of the end (--out grab.png)
                        _save_array(grab_image_file(self.settings.result_file),
                                    self._monitor.snapshot())
            world = getattr(getattr(self, "ctx", None), "sim", None)
            if world is not None and world.world is not None:
                with _suppress():
                    r["ground_truth"] = {k: [float(x) for x in v]
                                         for k, v in world.world.ground_truth().items()}
        if self.settings.result_file is not None:
            with _suppress():
                write_bytes_atomically(self.settings.result_file,
                                       (json.dumps(r, indent=1, sort_keys=True) + "\n")
                                       .encode("utf-8"))


def _report_topics(plan: RuntimePlan) -> set[str]:
    """The topics whose last message the run's report needs (what in-process reads off
    the bus at the end): world state's objects."""
    node = plan.component(world_state_kind.KIND.name)
    return {node.params["objects_topic"]} if node is not None else set()


def _kernel_state(k: Any) -> dict[str, Any]:
    estop = k.estop
    return {
        "estop": None if estop is None else {
            "step": estop.step, "sim_time": estop.stamp, "kind": estop.kind,
            "links": list(estop.links), "min_distance_m": estop.min_distance_m,
            "cell": list(estop.cell) if estop.cell is not None else None,
            "detail": estop.detail, "reason": getattr(estop, "reason", ""),
            "extra": dict(getattr(estop, "extra", {}))},
        "accepted": k.accepted, "rejected": dict(k.rejected),
        "check_ms_total": k.check_ms_total, "check_ms_max": k.check_ms_max,
        "checks_run": k.checks_run,
        # for report.grab (runner/report.kernel_grab_state: the same shape in-process)
        "grasp_verified_ticks": k.grasp_verified_ticks,
        "grasp_events": [[t, e.reason.value, e.track_id] for t, e in k.grasp_events],
    }


def grab_image_file(result_file: Path) -> Path:
    """Where the simulator's process of a --grab run leaves its end picture (.npy)."""
    return result_file.with_name(result_file.name.removesuffix(".json") + ".grab.npy")


def _save_array(path: Path, image: Any) -> None:
    import io

    import numpy as np

    buf = io.BytesIO()
    np.save(buf, np.ascontiguousarray(image), allow_pickle=False)
    write_bytes_atomically(path, buf.getvalue())


def _suppress() -> contextlib.suppress:
    # The result file and close run on every way out: nothing there may raise.
    return contextlib.suppress(Exception)
