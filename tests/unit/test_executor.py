"""Executor: deterministic multi-rate schedule, seeded RNG, timing, and fault handling."""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pytest

from openral_cfg.compiler.plan import ComponentNode, RobotRef, RuntimePlan
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.kinds.task_controller import TaskControllerParams
from openral_cfg.runtime.bus import Bus
from openral_cfg.runtime.component import (
    REGISTRY,
    Component,
    RuntimeContext,
    component_rng,
    load_registry,
)
from openral_cfg.runtime.executor import BuildError, ComponentFault, build
from openral_cfg.runtime.tf import TfBuffer
from openral_cfg.safety.params import KernelPosture

KIND = "task_controller"  # a real kind (nodes are validated); its class is swapped below


class Probe(Component[TaskControllerParams]):
    """Records its calls in a shared log; fails on demand."""

    params_model = TaskControllerParams
    log: ClassVar[list[tuple[str, Any]]] = []
    fail_at: ClassVar[dict[str, float]] = {}
    fail_close: ClassVar[set[str]] = set()

    def start(self) -> None:
        self.log.append(("start", self.name))
        if self.fail_at.get(self.name) == -1.0:
            raise RuntimeError("start failed")

    def step(self, t: float) -> None:
        self.log.append((self.name, t))
        self.last_draw = float(self.rng.random())  # type: ignore[attr-defined]
        if self.name in self.fail_at and t >= self.fail_at[self.name]:
            raise ValueError(f"boom at {t}")

    def close(self) -> None:
        self.log.append(("close", self.name))
        if self.name in self.fail_close:
            raise RuntimeError("close failed")


@pytest.fixture(autouse=True)
def probe_registry(monkeypatch: pytest.MonkeyPatch) -> None:
    load_registry()  # real modules register first; then swap in the probe
    monkeypatch.setitem(REGISTRY, KIND, Probe)
    Probe.log, Probe.fail_at, Probe.fail_close = [], {}, set()


def _node(name: str, rate: float) -> ComponentNode:
    return ComponentNode(name=name, kind=KIND, publishes=(), subscribes=(),
                         params={"rate_hz": rate, "home_joint_positions": {}})


def _plan(*nodes: ComponentNode) -> RuntimePlan:
    posture = KernelPosture(checks=("envelope", "self_collision"), world_voxel_enabled=False,
                            max_joint_speed_factor=0.5, world_voxel_margin_m=0.02,
                            world_voxel_max_cells=1000, world_voxel_deadline_s=1.0)
    robot = RobotRef(name="r", description_path="r/robot.yaml", embodiment_kind="other",
                     base_frame="base_link", odom_frame="odom", map_frame="map")
    return RuntimePlan(robot=robot, options=LaunchOptions(), scene=None, detection_camera=None,
                       rejected_cameras=(), tf_broadcasts=(), kernel=posture, components=nodes)


def _ctx(seed: int = 7) -> RuntimeContext:
    return RuntimeContext(bus=Bus(), tf=TfBuffer(), seed=seed, robots_dir=Path("."),
                          scenes_dir=Path("."), plan_hash="")


def test_multi_rate_schedule_in_plan_order() -> None:
    ex = build(_plan(_node("fast", 50), _node("slow", 10), _node("odd", 20)), _ctx())
    result = ex.run(0.2)
    assert result.ok and result.ticks == 11 and result.sim_time == pytest.approx(0.2)
    steps = [e for e in Probe.log if e[0] not in ("start", "close")]
    fast = [t for n, t in steps if n == "fast"]
    assert fast == pytest.approx([k / 50 for k in range(11)])
    assert [t for n, t in steps if n == "slow"] == pytest.approx([0.0, 0.1, 0.2])
    # 20 Hz does not divide 50 Hz: each period steps at its first base tick.
    assert [t for n, t in steps if n == "odd"] == pytest.approx([0.0, 0.06, 0.1, 0.16, 0.2])
    at_zero = [n for n, t in steps if t == 0.0]
    assert at_zero == ["fast", "slow", "odd"]  # plan order within a tick
    assert result.timings["fast"].calls == 11 and result.timings["fast"].total_ms >= 0.0


def test_rates_that_do_not_divide_the_base_rate_are_reproducible() -> None:
    a = build(_plan(_node("base", 50), _node("seven", 7)), _ctx())
    a.run(1.0)
    first = [t for n, t in Probe.log if n == "seven"]
    Probe.log = []
    build(_plan(_node("base", 50), _node("seven", 7)), _ctx()).run(1.0)
    assert [t for n, t in Probe.log if n == "seven"] == first
    assert len(first) == 7 + 1  # periods 0..7 within [0, 1]


def test_run_continues_from_where_it_stopped() -> None:
    ex = build(_plan(_node("fast", 10)), _ctx())
    ex.run(0.3)
    ex.run(0.2)
    assert [t for n, t in Probe.log if n == "fast"] == pytest.approx([k / 10 for k in range(6)])
    stopped = ex.run(10.0, on_tick=lambda t: t >= 0.7)
    assert stopped.sim_time == pytest.approx(0.7)


def test_fault_stops_closes_everyone_and_reports() -> None:
    Probe.fail_at = {"b": 0.1}
    Probe.fail_close = {"a"}  # a failing close must not stop c from closing
    ex = build(_plan(_node("a", 50), _node("b", 50), _node("c", 50)), _ctx())
    result = ex.run(5.0)
    assert isinstance(result.fault, ComponentFault)
    assert result.fault.component_name == "b" and result.fault.phase == "step"
    assert isinstance(result.fault.exception, ValueError)
    assert result.fault.sim_time == pytest.approx(0.1)
    assert "boom" in str(result.fault) and "ValueError" in result.fault.traceback
    assert not any(n == "c" and t >= 0.1 for n, t in Probe.log)  # stopped mid-tick
    assert sorted(n for e, n in Probe.log if e == "close") == ["a", "b", "c"]
    with pytest.raises(RuntimeError, match="closed"):
        ex.run(1.0)


def test_fault_in_start_is_reported_too() -> None:
    Probe.fail_at = {"b": -1.0}
    result = build(_plan(_node("a", 10), _node("b", 10)), _ctx()).run(1.0)
    assert result.fault is not None and result.fault.phase == "start"
    assert not [e for e in Probe.log if e[0] == "a"]  # nothing stepped


def test_unimplemented_kind_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    # The registry is derived from the kind declarations: a kind whose runtime class
    # cannot be imported has no implementation.
    from dataclasses import replace

    from openral_cfg import kinds

    monkeypatch.delitem(REGISTRY, KIND)
    monkeypatch.setattr(kinds, "KINDS", tuple(
        replace(k, runtime="openral_cfg.components.nowhere:Nothing")
        if k.name == KIND else k for k in kinds.KINDS))
    with pytest.raises(BuildError, match=r"task_controller.*component ctl"):
        build(_plan(_node("ctl", 10)), _ctx())


def test_seeded_rng_per_component() -> None:
    ex = build(_plan(_node("a", 10), _node("b", 10)), _ctx(seed=3))
    ex.run(0.0)
    a, b = ex.component("a"), ex.component("b")
    assert a.last_draw != b.last_draw  # type: ignore[attr-defined]
    assert a.last_draw == component_rng(3, "a").random()  # type: ignore[attr-defined]
    assert component_rng(3, "a").random() != component_rng(4, "a").random()
    np.testing.assert_array_equal(component_rng(3, "a").random(4), component_rng(3, "a").random(4))
    with pytest.raises(KeyError):
        ex.component("missing")


class FakeStage:
    """A Stage run in-process: what the executor hands it, tick by tick."""

    def __init__(self, fail_at_tick: int | None = None) -> None:
        self.calls: list[tuple[int, float, list[str]]] = []
        self.started = self.closed = 0
        self.fail_at_tick = fail_at_tick

    def start(self) -> None:
        self.started += 1

    def at_tick(self, tick: int, t: float, due: list[str]) -> list[tuple[str, float]]:
        from openral_cfg.runtime.executor import StageFault

        if tick == self.fail_at_tick:
            raise StageFault("b", ValueError("worker boom"), "step", 0.1, "tb")
        self.calls.append((tick, t, due))
        return [(name, 1.5) for name in due]

    def close(self) -> None:
        self.closed += 1


def _staged_plan(*nodes: ComponentNode, stage: tuple[str, ...]) -> RuntimePlan:
    from openral_cfg.compiler.plan import PipelinePlan

    plan = _plan(*nodes)
    return plan.model_copy(update={"pipeline": PipelinePlan(
        components=stage, latency_s=0.1, latency_ticks=1, base_hz=20.0)})


def test_a_stage_takes_its_components_place_every_tick() -> None:
    fake = FakeStage()
    plan = _staged_plan(_node("a", 20), _node("b", 10), _node("c", 5), _node("d", 20),
                        stage=("b", "c"))
    ex = build(plan, _ctx(), stage=lambda plan, ctx, nodes: fake)
    result = ex.run(0.2)
    assert result.ok and fake.started == 1
    # Every tick, at the stage's place, with the stage's components due then.
    assert [c[0] for c in fake.calls] == [0, 1, 2, 3, 4]
    assert [c[2] for c in fake.calls] == [["b", "c"], [], ["b"], [], ["b", "c"]]
    assert [e for e in Probe.log if e[0] in ("a", "d", "b", "c")][:3] == [
        ("a", 0.0), ("d", 0.0), ("a", 0.05)]  # b and c never stepped here
    assert ex.timings["b"].calls == 3 and ex.timings["b"].total_ms == 4.5
    assert ex.stage_timing.calls == 5
    ex.close()
    assert fake.closed >= 1


def test_a_stage_fault_is_a_component_fault_naming_its_component() -> None:
    fake = FakeStage(fail_at_tick=2)
    plan = _staged_plan(_node("a", 20), _node("b", 10), stage=("b",))
    ex = build(plan, _ctx(), stage=lambda plan, ctx, nodes: fake)
    result = ex.run(1.0)
    assert result.fault is not None
    assert result.fault.component_name == "b" and result.fault.phase == "step"
    assert isinstance(result.fault.exception, ValueError)
    assert result.ticks == 3 and fake.closed >= 1
