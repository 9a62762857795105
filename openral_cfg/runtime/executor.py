"""Build a plan's components and step them deterministically on a simulated clock.

Schedule: a base tick at the highest component rate; tick k is sim time k / base_hz.
Component i steps at tick k iff its period counter floor(k · rate_i / base_hz) advanced
(always at k = 0), computed with exact fractions, so a 10 Hz camera under a 50 Hz
simulator steps on ticks 0, 5, 10, ... and rates that do not divide the base rate still
step on a fixed, reproducible set of ticks. Within a tick, components step in plan order.

Faults: if a component raises (in start or step), the executor stops stepping, closes
every component (each close guarded) and returns a ``ComponentFault`` in the result, so
a broken component never leaves the run hanging or half-closed.

A pipelined plan (``plan.pipeline``, built with a ``StageFactory``): the perception
stage's components are stepped by a ``Stage`` (runtime/pipeline.py) in a worker; in this
list they are ``RemoteComponent`` placeholders, and at the stage's place in plan order
the executor hands the stage the tick (``Stage.at_tick``): the stage delivers what is due
and takes this tick's inputs. A fault the stage reports (``StageFault``) is a
``ComponentFault`` naming the stage's component, like any other.
"""

from __future__ import annotations

import contextlib
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Protocol

from openral_cfg.compiler.plan import ComponentNode, RuntimePlan
from openral_cfg.runtime.component import REGISTRY, Component, RuntimeContext, load_registry
from openral_cfg.runtime.ports import PortError

OnTick = Callable[[float], bool | None]  # return True to stop after this tick


class StageFault(Exception):
    """A component the stage runs failed (in build, start or step): which, and how."""

    def __init__(self, component_name: str, exception: BaseException, phase: str,
                 sim_time: float, tb: str) -> None:
        super().__init__(f"{component_name} failed in {phase}: {exception}")
        self.component_name = component_name
        self.exception = exception
        self.phase = phase
        self.sim_time = sim_time
        self.tb = tb


class Stage(Protocol):
    """Steps some of the plan's components elsewhere (runtime/pipeline.py)."""

    def start(self) -> None: ...

    def at_tick(self, tick: int, t: float, due: list[str]) -> list[tuple[str, float]]:
        """Deliver what is due at ``tick``, then take this tick's inputs for the
        components ``due`` now; returns (component, step wall ms) of what was delivered.
        Raises StageFault."""
        ...

    def close(self) -> None: ...


StageFactory = Callable[[RuntimePlan, RuntimeContext, "list[ComponentNode]"], Stage]


class RemoteComponent:
    """Stands in the executor's list for a component a ``Stage`` runs: its name and rate
    give the schedule; it is never stepped here, and closing it closes the stage."""

    def __init__(self, node: ComponentNode, stage: Stage) -> None:
        self.node = node
        self.name = node.name
        self.rate_hz = float(node.params["rate_hz"])
        self.stage = stage

    def start(self) -> None:
        """Started by the stage, at its first component's place."""

    def step(self, t: float) -> None:
        raise RuntimeError(f"{self.name} is stepped by its pipeline stage")

    def close(self) -> None:
        self.stage.close()


class BuildError(RuntimeError):
    """A plan component could not be constructed; names the component and its kind.
    ``code`` is the diagnostic code when the cause has its own (a port violation)."""

    def __init__(self, message: str, code: str | None = None) -> None:
        super().__init__(message)
        self.code = code


@dataclass(frozen=True)
class ComponentFault:
    component_name: str
    exception: BaseException
    phase: str  # "start" or "step"
    sim_time: float
    traceback: str

    def __str__(self) -> str:
        return (f"{self.component_name} failed in {self.phase} at t={self.sim_time:.3f} s: "
                f"{type(self.exception).__name__}: {self.exception}")


@dataclass
class Timing:
    """Wall time spent in one component's step()."""

    calls: int = 0
    total_ms: float = 0.0

    @property
    def mean_ms(self) -> float:
        return self.total_ms / self.calls if self.calls else 0.0


@dataclass(frozen=True)
class RunResult:
    ticks: int
    sim_time: float
    fault: ComponentFault | None
    timings: dict[str, Timing] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.fault is None


def _fraction(rate_hz: float) -> Fraction:
    return Fraction(rate_hz).limit_denominator(1_000_000)


class Executor:
    def __init__(self, components: list[Component[Any]], stage: Stage | None = None) -> None:
        if not components:
            raise BuildError("the plan has no components to run")
        self._components = components
        self.stage = stage
        remote = [i for i, c in enumerate(components) if isinstance(c, RemoteComponent)]
        self._stage_first = remote[0] if remote else -1
        self._stage_members = frozenset(remote)
        # Wall time of the main loop at the stage's place: waiting for a result that is
        # due, delivering it and handing over the next inputs (the stage's components'
        # own step time is in ``timings``, measured where they run).
        self.stage_timing = Timing()
        self._rates = [_fraction(c.rate_hz) for c in components]
        self.base_hz = max(self._rates)
        self.timings = {c.name: Timing() for c in components}
        self._tick = 0  # next tick to run
        self._started = False
        self._closed = False
        self.fault: ComponentFault | None = None

    # -- access ------------------------------------------------------------------------
    def component(self, name: str) -> Component[Any]:
        for c in self._components:
            if c.name == name:
                return c
        raise KeyError(f"no component named {name!r} (have: "
                       f"{', '.join(c.name for c in self._components)})")

    @property
    def components(self) -> tuple[Component[Any], ...]:
        return tuple(self._components)

    @property
    def now(self) -> float:
        """Sim time of the tick being run (the one about to run between ticks)."""
        return float(self._tick / self.base_hz)

    @property
    def sim_time(self) -> float:
        """Time of the last tick run (0.0 before the first)."""
        return float(max(self._tick - 1, 0) / self.base_hz)

    def due(self, index: int, tick: int) -> bool:
        rate = self._rates[index]
        return tick == 0 or (tick * rate // self.base_hz) != ((tick - 1) * rate // self.base_hz)

    # -- running -----------------------------------------------------------------------
    def start(self) -> ComponentFault | None:
        if self._started:
            return self.fault
        self._started = True
        for i, c in enumerate(self._components):
            try:
                if i == self._stage_first and self.stage is not None:
                    self.stage.start()
                else:
                    c.start()
            except StageFault as fault:
                self._stage_failed(fault)
                break
            except Exception as exc:
                self._fail(c, exc, "start", 0.0)
                break
        return self.fault

    def run(self, duration_s: float, on_tick: OnTick | None = None) -> RunResult:
        """Run ticks up to and including sim time (time so far + duration_s)."""
        if self._closed:
            raise RuntimeError("executor is closed")
        first = self._tick
        if self.start() is None:
            # Ticks are counted, never accumulated as floats: the last tick is the one
            # nearest to (time of the last tick run) + duration.
            done = max(first - 1, 0)
            last = done + round(Fraction(duration_s) * self.base_hz)
            while self._tick <= last and self.fault is None:
                t = float(self._tick / self.base_hz)
                self._step_tick(t)
                self._tick += 1
                if self.fault is None and on_tick is not None and on_tick(t):
                    break
        return RunResult(ticks=self._tick - first, sim_time=self.sim_time, fault=self.fault,
                         timings=dict(self.timings))

    def step_at(self, tick: int, base_hz: Fraction) -> None:
        """Step the components due at ``tick`` of a schedule whose base rate is
        ``base_hz`` (one process of a DDS run: the plan's base rate, not this executor's
        own, so every process steps each component on the same ticks as in-process).
        A fault is left in ``self.fault``, as in ``run``."""
        self.base_hz = base_hz
        self._tick = tick
        self._step_tick(float(tick / base_hz))
        self._tick = tick + 1

    def _step_tick(self, t: float) -> None:
        for i, c in enumerate(self._components):
            if i in self._stage_members:
                if i == self._stage_first and not self._stage_tick(t):
                    return
                continue
            if not self.due(i, self._tick):
                continue
            t0 = time.perf_counter()
            try:
                c.step(t)
            except Exception as exc:
                self._fail(c, exc, "step", t)
                return
            finally:
                timing = self.timings[c.name]
                timing.calls += 1
                timing.total_ms += (time.perf_counter() - t0) * 1e3

    def _stage_tick(self, t: float) -> bool:
        """The stage's turn in tick ``self._tick``; False after a fault."""
        assert self.stage is not None
        due = [self._components[i].name for i in sorted(self._stage_members)
               if self.due(i, self._tick)]
        t0 = time.perf_counter()
        try:
            delivered = self.stage.at_tick(self._tick, t, due)
        except StageFault as fault:
            self._stage_failed(fault)
            return False
        finally:
            self.stage_timing.calls += 1
            self.stage_timing.total_ms += (time.perf_counter() - t0) * 1e3
        for name, ms in delivered:
            timing = self.timings[name]
            timing.calls += 1
            timing.total_ms += ms
        return True

    def _stage_failed(self, fault: StageFault) -> None:
        self.fault = ComponentFault(component_name=fault.component_name,
                                    exception=fault.exception, phase=fault.phase,
                                    sim_time=fault.sim_time, traceback=fault.tb)
        self.close()

    def _fail(self, c: Component[Any], exc: Exception, phase: str, t: float) -> None:
        self.fault = ComponentFault(
            component_name=c.name, exception=exc, phase=phase, sim_time=t,
            traceback="".join(traceback.format_exception(exc)),
        )
        self.close()

    def close(self) -> None:
        """Close every component in reverse plan order; never raises."""
        if self._closed:
            return
        self._closed = True
        _close_all(self._components)

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _close_all(components: list[Component[Any]]) -> None:
    """Close in reverse order (dependents before what they use); never raises."""
    for c in reversed(components):
        with contextlib.suppress(Exception):  # one failing close must not skip the rest
            c.close()


def build(plan: RuntimePlan, ctx: RuntimeContext, stage: StageFactory | None = None
          ) -> Executor:
    """Construct every component of ``plan`` in plan order (through the registry). With
    ``stage`` and a pipelined plan, the pipeline's components are the stage's (started
    first, so its worker builds them while the rest is built here)."""
    load_registry()
    missing = [n for n in plan.components if n.kind not in REGISTRY]
    if missing:
        raise BuildError("no runtime implementation for component kind(s) "
                         + ", ".join(f"{n.kind} (component {n.name})" for n in missing))
    staged = set(plan.pipeline.components) if plan.pipeline and stage is not None else set()
    the_stage = (stage(plan, ctx, [n for n in plan.components if n.name in staged])
                 if staged and stage is not None else None)
    built: list[Component[Any]] = []
    for node in plan.components:
        if the_stage is not None and node.name in staged:
            built.append(RemoteComponent(node, the_stage))  # type: ignore[arg-type]
            continue
        try:
            comp = REGISTRY[node.kind](node, ctx)
        except Exception as exc:
            _close_all(built)
            if the_stage is not None:
                the_stage.close()
            raise BuildError(f"cannot build component {node.name} ({node.kind}): "
                             f"{type(exc).__name__}: {exc}",
                             code=getattr(exc, "code", None) if isinstance(exc, PortError)
                             else None) from exc
        built.append(comp)
    if the_stage is not None:
        ready = getattr(the_stage, "wait_ready", None)
        try:
            if ready is not None:
                ready()
        except StageFault as fault:
            _close_all(built)
            node = plan.component_named(fault.component_name)
            kind = node.kind if node is not None else "pipeline"
            raise BuildError(f"cannot build component {fault.component_name} ({kind}): "
                             f"{type(fault.exception).__name__}: {fault.exception}",
                             code=getattr(fault.exception, "code", None)
                             if isinstance(fault.exception, PortError) else None
                             ) from fault.exception
    return Executor(built, the_stage)
