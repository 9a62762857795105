"""The pipelined in-process run: perception in a worker process, one tick-exact latency.

The plan's perception stage (``plan.pipeline.components``: octomap, voxel bridge,
detector, world state, contiguous in plan order) runs in a spawned worker process while
the main loop simulates, renders and judges commands. A thread would not do: pyoctomap's
``insertPointCloud`` and most of the stage's Python hold the GIL, and a Python-busy
thread next to the main loop slowed every main-loop component several times over (the
convoy effect: the main thread waits up to the switch interval each time it comes back
from a GIL-free MuJoCo call), measured in docs/runtime.md.

Determinism, whatever the machine's load. What the stage sees at tick k and when its
results reach the rest of the plan are pure functions of the plan and seed:

- Inputs: a subscription on the main bus per topic the stage subscribes to records every
  message in publish order (a callback, at publish time, so nothing is read later from a
  structure the main loop mutates). At the stage's place in plan order of a tick where
  one of its components is due, the record so far is the job's input: the worker
  publishes it, in order, on its own bus (so its components' queues and TF buffers are
  exactly what they would hold in the serial run) and steps the due components in plan
  order. Their outputs (everything they publish, in order) come back as the result.
- Delivery: the result of tick k's job is published on the main bus at tick k + L
  (``plan.pipeline.latency_ticks``), at the stage's place in plan order, before tick
  k + L's job is taken. The main loop blocks there until that result has arrived (bounded:
  ``RESULT_TIMEOUT_S``), so a result is never delivered early, late or skipped because of
  the wall clock. Stamps stay the sensors' stamps: a consumer judging age by stamp (the
  kernel's voxel deadline, the world state's staleness) sees results L older. A job
  still in flight when the run ends is never delivered.
- Outputs for another process: ``prepare`` (passed by the runner, picklable) turns a
  message holding live state into a copy at publish time: with a recorder or live view
  the octree handle's live tree becomes its snapshot, as the recorder would take it then
  (``wire.convert.detached``, ~2 ms a tree); without, the tree stays behind
  (``drop_live_state``): no main-side consumer reads it.

Rendering: the cameras the run moves to the worker (``worker_cameras``, from
``plan.pipeline.worker_cameras``; runtime/render_offload.py) are rendered there: the bridge
puts a ``RenderJob`` (or, at start, the model's ``RenderSetup``) into the input record at
its place, and the worker, replaying the record, renders it there with its own world
(components/worker_render.py) and publishes the bridge's messages on its bus, so its
components see the very messages, in the very order, of the serial run. Their topics are
then not taken from the main bus: nothing is published on it.

Faults: a component that raises in the worker comes back as a ``StageFault`` naming it,
with the exception itself (exit 3 like a serial fault); a worker that dies or does not
answer in time is a fault naming the component it was stepping. The worker is ended on
every path out (``close``: asked, then terminated, then killed, each bounded), and by
itself when the run's process is gone (its pipe closes).
"""

from __future__ import annotations

import contextlib
import os
import pickle
import queue
import signal
import socket
import subprocess
import sys
import threading
import time
import traceback
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, replace
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from openral_cfg.compiler.plan import ComponentNode, RuntimePlan
from openral_cfg.contracts.messages import OctreeHandle
from openral_cfg.runtime.bus import Bus, MessageBus
from openral_cfg.runtime.component import Component, RuntimeContext
from openral_cfg.runtime.executor import StageFault
from openral_cfg.runtime.render_offload import RenderJob, RenderOffload, RenderSetup

READY_TIMEOUT_S = 60.0  # the worker's interpreter start, imports and component builds
RESULT_TIMEOUT_S = 30.0  # one job (a perception step is ~25 ms on an idle machine)
CLOSE_TIMEOUT_S = 3.0
POLL_S = 0.1  # how often a wait checks that the worker is alive
# The worker runs below the main loop's priority. The main loop is the critical path (it
# renders, and llvmpipe wants both cores while it does); the worker has a perception
# period of slack and takes the CPU the renderer leaves. Measured on the 2-core machine,
# README run RTF (medians of 3) with llvmpipe on two threads: idle, 3.95 at nice 0 and
# 4.12 at 10; at a load of ~2, 3.17 at 0, 3.53 at 5, 3.80 at 10, 3.70 at 19 (on one
# render thread, runner/inprocess.py, it makes no difference: 4.74 and 4.66). Only wall
# time moves: what is delivered when is fixed by the latency, not by the schedule.
WORKER_NICE = 10
Prepare = Callable[[Any], Any]


class PipelineWorkerError(RuntimeError):
    """The perception worker ended, or did not answer in time."""


@dataclass(frozen=True)
class WorkerConfig:
    """Everything the worker builds its components from (picklable)."""

    plan_json: str
    names: tuple[str, ...]
    seed: int
    robots_dir: str
    scenes_dir: str
    prepare: Prepare | None = None
    nice: int = 10  # WORKER_NICE
    render_cameras: tuple[str, ...] = ()  # rendered here (components/worker_render.py)
    # Tests: every (topic, message) the worker renders is appended, pickled, to this file
    # (the frames a run rendered in its worker are otherwise on no bus one can read).
    render_log: str | None = None
    # Tests: (component, sim time, "raise" | "exit" | "skip"): from the first job at or
    # after that time, that component's step raises, or the worker exits, or the
    # component is no longer stepped (a perception stage that went quiet).
    fault_at: tuple[str, float, str] | None = None


def drop_live_state(msg: Any) -> Any:
    """The ``prepare`` of a run in which nothing reads an octree handle's tree on the
    main side (no recorder, no live view): the tree stays in the worker, the handle's
    occupied-leaf snapshot (what consumers read) travels."""
    if isinstance(msg, OctreeHandle) and msg.tree is not None:
        return replace(msg, tree=None)
    return msg


def _dumps(obj: Any) -> bytes:
    return pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)


def _portable(exc: BaseException) -> BaseException:
    """The exception itself if it survives pickling, else a RuntimeError saying it."""
    try:
        pickle.loads(_dumps(exc))
        return exc
    except Exception:
        return RuntimeError(f"{type(exc).__name__}: {exc}")


# -- the worker (child process) ------------------------------------------------------

class _Worker:
    def __init__(self, cfg: WorkerConfig, conn: Connection) -> None:
        from openral_cfg import kinds

        self.cfg = cfg
        self.conn = conn
        self.plan = RuntimePlan.model_validate_json(cfg.plan_json)
        self.bus = Bus()
        self.ctx = RuntimeContext(bus=self.bus, seed=cfg.seed, robots_dir=Path(cfg.robots_dir),
                                  scenes_dir=Path(cfg.scenes_dir),
                                  plan_hash=self.plan.plan_hash)
        self.outputs: list[tuple[str, Any]] | None = None  # collecting while stepping
        self.bus.add_tap(self._collect)
        specs = {k.name: k for k in kinds.KINDS}
        self.render: Any = None  # a WorkerRender, when cameras render here
        self.render_ms: list[float] = []  # this job's frames
        if cfg.render_cameras:
            self._build_render()
        self.components: list[Component[Any]] = []
        for name in cfg.names:
            node = self.plan.component_named(name)
            assert node is not None
            self._mark(name)
            cls = specs[node.kind].runtime_class()
            cls.kind = node.kind
            self.components.append(cls(node, self.ctx))

    def _build_render(self) -> None:
        # Through the bridge's kind, as the components are built: the runtime does not
        # import the components (MuJoCo and the GL context load here, only when needed).
        from openral_cfg.kinds import sim_sensor_bridge

        kind = sim_sensor_bridge.KIND
        bridge = self.plan.component(kind.name)
        self._mark(bridge.name if bridge is not None else "")
        self.render = kind.runtime_class().worker_render(
            self.plan, self.cfg.render_cameras, self.bus, Path(self.cfg.robots_dir),
            Path(self.cfg.scenes_dir))

    def _mark(self, name: str) -> None:
        """Say which component is about to run, so a worker that dies in it is named."""
        if name:
            self.conn.send_bytes(_dumps(("in", name)))

    def _collect(self, topic: str, msg: Any) -> None:
        if self.outputs is not None:
            prepare = self.cfg.prepare
            self.outputs.append((topic, prepare(msg) if prepare is not None else msg))

    def _replay(self, inputs: list[tuple[str, Any]], t: float, phase: str
                ) -> tuple[Any, ...] | None:
        """Publish the record in order, rendering the frames in it at their places; a
        fault reply if a render failed (naming the bridge), else None."""
        self.render_ms = []
        for topic, msg in inputs:
            if not isinstance(msg, RenderJob | RenderSetup):
                self.bus.publish(topic, msg)
                continue
            self._mark(self.render.name)
            t0 = time.perf_counter()
            try:
                if isinstance(msg, RenderSetup):
                    self.render.check(msg)
                elif not self._injected(self.render.name, msg.t):
                    frame = self.render.render(msg)
                    self.render_ms.append((time.perf_counter() - t0) * 1e3)
                    self._log(frame)
            except Exception as exc:
                return ("fault", self.render.name, _portable(exc), phase,
                        msg.t if isinstance(msg, RenderJob) else t,
                        "".join(traceback.format_exception(exc)))
        return None

    def _log(self, frame: list[tuple[str, Any]]) -> None:
        if self.cfg.render_log is not None:
            with open(self.cfg.render_log, "ab") as fh:
                for item in frame:
                    pickle.dump(item, fh, protocol=pickle.HIGHEST_PROTOCOL)

    def start(self, inputs: list[tuple[str, Any]]) -> tuple[Any, ...]:
        fault = self._replay(inputs, 0.0, "start")
        if fault is not None:
            return fault
        self.outputs = []
        for c in self.components:
            self._mark(c.name)
            try:
                c.start()
            except Exception as exc:
                return ("fault", c.name, _portable(exc), "start", 0.0,
                        "".join(traceback.format_exception(exc)))
        out, self.outputs = self.outputs, None
        return ("started", out)

    def job(self, tick: int, t: float, inputs: list[tuple[str, Any]], due: list[str]
            ) -> tuple[Any, ...]:
        fault = self._replay(inputs, t, "step")
        if fault is not None:
            return fault
        self.outputs = []
        timings: list[tuple[str, float]] = []
        for c in self.components:
            if c.name not in due:
                continue
            self._mark(c.name)
            t0 = time.perf_counter()
            try:
                if self._injected(c.name, t):
                    continue
                c.step(t)
            except Exception as exc:
                return ("fault", c.name, _portable(exc), "step", t,
                        "".join(traceback.format_exception(exc)))
            timings.append((c.name, (time.perf_counter() - t0) * 1e3))
        out, self.outputs = self.outputs, None
        return ("result", tick, out, timings, self.render_ms)

    def _injected(self, name: str, t: float) -> bool:
        """The test hook (WorkerConfig.fault_at); True: skip this step."""
        fault = self.cfg.fault_at
        if fault is None or fault[0] != name or t < fault[1] - 1e-9:
            return False
        if fault[2] == "skip":
            return True
        if fault[2] == "exit":
            os._exit(70)
        raise RuntimeError(f"injected pipeline fault in {name} at t={t:.3f} s")

    def close(self) -> None:
        for c in reversed(self.components):
            with contextlib.suppress(Exception):
                c.close()
        if self.render is not None:
            self.render.close()


def serve(fd: int) -> None:
    """The worker process (``python -c``, started by ProcessStage): its configuration
    comes first on the socket ``fd``; build, answer ready, then serve start/job/close in
    order. Ends on close, or when the run's process is gone (EOF on the socket)."""
    # Ctrl-C in a terminal reaches the whole process group: the run handles it and
    # ends this worker; a SIGINT must not kill it mid-answer.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    conn = Connection(fd)
    try:
        cfg = pickle.loads(conn.recv_bytes())
    except (EOFError, OSError):
        return
    assert isinstance(cfg, WorkerConfig)
    with contextlib.suppress(OSError):
        os.nice(cfg.nice)
    try:
        worker = _Worker(cfg, conn)
    except Exception as exc:  # the run names the component from the last "in"
        conn.send_bytes(_dumps(("fault", None, _portable(exc), "build", 0.0,
                                "".join(traceback.format_exception(exc)))))
        return
    conn.send_bytes(_dumps(("ready",)))
    try:
        while True:
            try:
                msg = pickle.loads(conn.recv_bytes())
            except (EOFError, OSError):
                return
            if msg[0] == "close":
                return
            reply = worker.start(msg[1]) if msg[0] == "start" else worker.job(*msg[1:])
            conn.send_bytes(_dumps(reply))
    finally:
        worker.close()


# -- the run's side ------------------------------------------------------------------

# The worker is one core's worth of work beside the main loop's: its numpy and BLAS stay
# on one thread (a BLAS pool spinning on the second core would take it from the
# renderer). Read by the libraries when they load: the worker's environment only.
WORKER_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
# Likewise llvmpipe, for the cameras the worker renders (one set by the user is kept, as
# on the main loop: runner/inprocess.py). The thread count does not change a pixel
# (tests/sim/test_worker_render.py).
RENDER_THREADS = ("LP_NUM_THREADS", "1")


def _worker_environment() -> dict[str, str]:
    env = dict(os.environ, **WORKER_ENV)
    env.setdefault(*RENDER_THREADS)
    # The worker imports openral_cfg from where this process did (a checkout or a wheel).
    root = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
    return env


class ProcessStage:
    """The executor's ``Stage`` for a pipelined plan: the worker process, the input
    record, the jobs in flight and their delivery."""

    def __init__(self, plan: RuntimePlan, ctx: RuntimeContext, nodes: list[ComponentNode],
                 prepare: Prepare | None = None,
                 fault_at: tuple[str, float, str] | None = None,
                 worker_cameras: tuple[str, ...] = (), render_log: str | None = None
                 ) -> None:
        assert plan.pipeline is not None
        self.bus: MessageBus = ctx.bus
        self.latency = plan.pipeline.latency_ticks
        self.names = tuple(n.name for n in nodes)
        self.offload: RenderOffload | None = None
        rendered: set[str] = set()  # topics the worker's renders publish on its bus
        if worker_cameras:
            self.offload = RenderOffload(frozenset(worker_cameras), self._record_render)
            ctx.sim.offload = self.offload  # before the simulator and bridge are built
            rendered = _camera_topics(plan, worker_cameras)
        own = {t for n in nodes for t in n.publishes} | rendered
        # Every topic a stage component reads from outside the stage.
        self.inputs = tuple(sorted({t for n in nodes for t in n.subscribes} - own))
        self.render_frames = 0  # frames the worker rendered, of delivered jobs
        self.render_ms = 0.0
        self._record: list[tuple[str, Any]] = []
        self._delivering = False
        self._inflight: deque[tuple[int, float]] = deque()  # (tick, t) of jobs sent
        self._closed = False
        self.jobs = 0
        self.delivered = 0
        cfg = WorkerConfig(plan_json=plan.model_dump_json(), names=self.names, seed=ctx.seed,
                           robots_dir=str(ctx.robots_dir), scenes_dir=str(ctx.scenes_dir),
                           prepare=prepare, nice=WORKER_NICE, fault_at=fault_at,
                           render_cameras=tuple(worker_cameras), render_log=render_log)
        self._in = self.names[0]  # the component the worker said it is running
        ours, theirs = socket.socketpair()
        try:
            # A fresh interpreter, not multiprocessing: its spawn would import the
            # caller's __main__ again, and a fork would copy GL and thread state.
            self.process = subprocess.Popen(
                [sys.executable, "-c", "import sys; from openral_cfg.runtime.pipeline "
                 f"import serve; serve({theirs.fileno()})"],
                pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL, env=_worker_environment())
        finally:
            theirs.close()
        self._conn = Connection(ours.detach())
        self._conn.send_bytes(_dumps(cfg))
        self._outbox: queue.Queue[bytes | None] = queue.Queue()
        self._send_error: BaseException | None = None
        self._sender = threading.Thread(target=self._send_loop, name="openral-pipeline-send",
                                        daemon=True)
        self._sender.start()

    @property
    def pid(self) -> int:
        return self.process.pid

    # -- the executor's side -----------------------------------------------------
    def wait_ready(self) -> None:
        reply = self._receive(READY_TIMEOUT_S, "build", 0.0)
        if reply[0] == "fault":
            self._raise(reply)
        if reply[0] != "ready":
            self._fail_protocol(reply, "build", 0.0)

    def start(self) -> None:
        for topic in self.inputs:
            # Bound per topic; a callback keeps publish order across topics.
            self.bus.subscribe(topic, "pipeline", callback=self._recorder(topic))
        self._send(("start", self._take()))
        reply = self._receive(READY_TIMEOUT_S, "start", 0.0)
        if reply[0] == "fault":
            self._raise(reply)
        if reply[0] != "started":
            self._fail_protocol(reply, "start", 0.0)
        self._deliver(reply[1])

    def at_tick(self, tick: int, t: float, due: list[str]) -> list[tuple[str, float]]:
        timings: list[tuple[str, float]] = []
        while self._inflight and self._inflight[0][0] + self.latency <= tick:
            sent, sent_t = self._inflight.popleft()
            reply = self._receive(RESULT_TIMEOUT_S, "step", sent_t)
            if reply[0] == "fault":
                self._raise(reply)
            if reply[0] != "result" or reply[1] != sent:
                self._fail_protocol(reply, "step", sent_t)
            self._deliver(reply[2])
            timings.extend(reply[3])
            self.render_frames += len(reply[4])
            self.render_ms += sum(reply[4])
            self.delivered += 1
        if due:
            self._send(("job", tick, t, self._take(), due))
            self._inflight.append((tick, t))
            self.jobs += 1
        return timings

    def close(self) -> None:
        """End the worker: asked, then terminated, then killed; never raises, bounded."""
        if self._closed:
            return
        self._closed = True
        self._outbox.put(_dumps(("close",)))
        self._outbox.put(None)
        self._sender.join(CLOSE_TIMEOUT_S)
        proc = self.process
        for end in (None, proc.terminate, proc.kill):
            if end is not None:
                with contextlib.suppress(OSError):
                    end()
            try:
                proc.wait(CLOSE_TIMEOUT_S if end is None else 1.0)
                break
            except subprocess.TimeoutExpired:
                continue
        with contextlib.suppress(Exception):
            self._conn.close()

    def kill_now(self) -> None:
        """The SIGTERM watchdog's last resort (runner/terminate.py): by pid, no waiting."""
        with contextlib.suppress(OSError):
            os.kill(self.process.pid, signal.SIGKILL)

    # -- internals -----------------------------------------------------------------
    def _recorder(self, topic: str) -> Callable[[Any], None]:
        def record(msg: Any) -> None:
            if not self._delivering:  # the stage's own outputs never come back to it
                self._record.append((topic, msg))
        return record

    def _record_render(self, item: RenderJob | RenderSetup) -> None:
        """The bridge's hand-over (``RenderOffload``): into the record, at its place."""
        self._record.append(("", item))

    def _take(self) -> list[tuple[str, Any]]:
        taken, self._record = self._record, []
        return taken

    def _deliver(self, outputs: list[tuple[str, Any]]) -> None:
        self._delivering = True
        try:
            for topic, msg in outputs:
                self.bus.publish(topic, msg)
        finally:
            self._delivering = False

    def _send(self, msg: tuple[Any, ...]) -> None:
        if self._send_error is not None:
            raise self._stage_fault(PipelineWorkerError(
                f"the perception worker cannot be reached: {self._send_error}"), "step", 0.0)
        self._outbox.put(_dumps(msg))  # written by the sender thread: never blocks here

    def _send_loop(self) -> None:
        while True:
            data = self._outbox.get()
            if data is None:
                return
            try:
                self._conn.send_bytes(data)
            except (OSError, ValueError) as exc:
                self._send_error = exc
                return

    def _receive(self, timeout_s: float, phase: str, t: float) -> tuple[Any, ...]:
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                if self._conn.poll(POLL_S):
                    reply = pickle.loads(self._conn.recv_bytes())
                    assert isinstance(reply, tuple)
                    if reply[0] == "in":
                        self._in = reply[1]
                        continue
                    return reply
            except (EOFError, OSError) as exc:
                with contextlib.suppress(subprocess.TimeoutExpired):
                    self.process.wait(1.0)  # a closed socket is usually an exit: say which
                code = self.process.poll()
                how = (f"it exited with code {code}" if code is not None
                       else f"its socket closed ({type(exc).__name__})")
                raise self._died(phase, t, how) from exc
            code = self.process.poll()
            if code is not None:
                raise self._died(phase, t, f"it exited with code {code}")
            if time.monotonic() > deadline:
                raise self._died(phase, t, f"it did not answer within {timeout_s:g} s")

    def _died(self, phase: str, t: float, how: str) -> StageFault:
        return self._stage_fault(PipelineWorkerError(
            f"the perception worker (pid {self.process.pid}) failed in {phase} of "
            f"{self._in} at t={t:.3f} s: {how}"), phase, t, self._in)

    def _stage_fault(self, exc: BaseException, phase: str, t: float,
                     name: str | None = None) -> StageFault:
        return StageFault(name or self.names[0], exc, phase, t,
                          "".join(traceback.format_exception(exc)))

    def _raise(self, reply: tuple[Any, ...]) -> None:
        _, name, exc, phase, t, tb = reply
        raise StageFault(name or self._in, exc, phase, t, tb)

    def _fail_protocol(self, reply: tuple[Any, ...], phase: str, t: float) -> None:
        raise self._stage_fault(PipelineWorkerError(
            f"the perception worker answered {reply[0]!r} out of turn"), phase, t)


def _camera_topics(plan: RuntimePlan, sensors: tuple[str, ...]) -> set[str]:
    from openral_cfg.kinds import sim_sensor_bridge
    from openral_cfg.kinds.sim_sensor_bridge import SimSensorBridgeParams

    bridge = plan.component(sim_sensor_bridge.KIND.name)
    if bridge is None:
        return set()
    return {t for c in bridge.typed(SimSensorBridgeParams).cameras if c.sensor in sensors
            for t in (c.depth_topic, c.points_topic) if t is not None}


def process_stage(prepare: Prepare | None = None,
                  fault_at: tuple[str, float, str] | None = None,
                  worker_cameras: tuple[str, ...] = (), render_log: str | None = None
                  ) -> Callable[[RuntimePlan, RuntimeContext, list[ComponentNode]], ProcessStage]:
    """A ``StageFactory`` for ``executor.build``; ``worker_cameras``: the cameras its
    worker renders (a subset of ``plan.pipeline.worker_cameras``)."""
    def make(plan: RuntimePlan, ctx: RuntimeContext, nodes: list[ComponentNode]
             ) -> ProcessStage:
        return ProcessStage(plan, ctx, nodes, prepare=prepare, fault_at=fault_at,
                            worker_cameras=worker_cameras, render_log=render_log)
    return make
