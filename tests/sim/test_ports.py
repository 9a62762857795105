"""The plan's wiring is the only wiring: what every component really opens equals what
its plan node declares, in full runs of every flag combination; a component that uses
a topic the plan does not give it fails at start with its code."""

from __future__ import annotations

import itertools
from collections import defaultdict
from typing import Any

import pytest
from conftest import ROBOTS, SCENES

from openral_cfg.compiler.graph import make_node
from openral_cfg.compiler.plan import RuntimePlan, seal
from openral_cfg.components.object_detector import ObjectDetector
from openral_cfg.compose import compile_robot
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.runner.inprocess import RunSettings, run_plan
from openral_cfg.runtime import executor as executor_mod
from openral_cfg.runtime.bus import Bus
from openral_cfg.runtime.component import RuntimeContext
from openral_cfg.safety.params import SafetyKernelParams
from openral_cfg.safety.verification import PlanVerification
from openral_cfg.trust import verify_for_run

pytestmark = pytest.mark.sim

FLAGS = list(itertools.product([False, True], repeat=4))


def _expected_refusals(robot: str, octomap: bool, detector: bool, grab: bool) -> set[str]:
    """The compile-time refusals of a flag combination, from DESIGN §4's rules (not from
    the compiler): only these may skip a run, and they must be exactly what is reported."""
    codes = set()
    if detector and not octomap:
        codes.add("OR401")  # the detector lifts detections with the octomap's depth
    if octomap and robot == "franka_panda":
        codes.add("OR403")  # franka_panda has no depth sensor
    if grab and not (octomap and detector):
        codes.add("OR450")  # a grab needs the map and the detector
    if grab and robot == "franka_panda":
        codes.add("OR451")  # a fixed arm: no base to drive
    return codes


def _compile(robot: str, octomap: bool, check: bool, detector: bool, grab: bool = False):
    options = LaunchOptions(enable_octomap=octomap, enable_octomap_kernel_check=check,
                            enable_object_detector=detector, grab="mug" if grab else None)
    return compile_robot(robot, ROBOTS, options)


def _plan(robot: str, octomap: bool, check: bool, detector: bool,
          grab: bool = False) -> RuntimePlan | None:
    return _compile(robot, octomap, check, detector, grab).plan


@pytest.mark.parametrize("robot", ["panda_mobile", "franka_panda"])
@pytest.mark.parametrize(("octomap", "check", "detector", "grab"), FLAGS,
                         ids=[f"octomap-{o}-check-{c}-det-{d}-grab-{g}" for o, c, d, g in FLAGS])
def test_real_ports_equal_the_plan(robot: str, octomap: bool, check: bool,
                                   detector: bool, grab: bool) -> None:
    compiled = _compile(robot, octomap, check, detector, grab)
    expected = _expected_refusals(robot, octomap, detector, grab)
    errors = {d.code for d in compiled.diagnostics if d.severity == "error"}
    plan = compiled.plan
    if plan is None:
        # Refused at compile time with exactly the expected codes: that is this case's
        # test (it passes; nothing to run).
        assert expected and errors == expected, (errors, expected)
        return
    assert not expected and not errors, (errors, expected)
    token = verify_for_run(plan, ROBOTS)
    assert isinstance(token, PlanVerification)
    bus = Bus()
    senders: dict[str, set[str]] = defaultdict(set)

    def tap(topic: str, msg: Any) -> None:
        senders[topic].add(type(msg).__name__)

    bus.add_tap(tap)
    ctx = RuntimeContext(bus=bus, seed=0, robots_dir=ROBOTS, scenes_dir=SCENES,
                         plan_hash=plan.plan_hash, verification=token)
    with executor_mod.build(plan, ctx) as ex:
        result = ex.run(0.6)
        assert result.ok, result.fault
        by_name = {n.name: n for n in plan.components}
        for comp in ex.components:
            node = by_name[comp.name]
            assert comp.ports.opened.subscribes == set(node.subscribes), comp.name
            assert comp.ports.opened.publishes == set(node.publishes), comp.name
    # And nothing reached the bus on a topic no node publishes.
    declared = {t for n in plan.components for t in n.publishes}
    assert senders and set(senders) <= declared


def test_publishing_on_an_undeclared_topic_fails_at_start(monkeypatch) -> None:
    plan = _plan("panda_mobile", True, False, True)
    assert plan is not None
    original = ObjectDetector.start

    def start(self: ObjectDetector) -> None:
        original(self)
        self.ports.publisher("/openral/kernel/joint_command")  # the simulator's input

    monkeypatch.setattr(ObjectDetector, "start", start)
    out = run_plan(plan, RunSettings(robots_dir=ROBOTS, scenes_dir=SCENES, duration_s=0.5))
    assert out.exit_code == 1
    assert [d.code for d in out.diagnostics] == ["OR506"]
    assert "object_detector" in out.diagnostics[0].message
    assert out.report is not None and out.report.timing.sim_s == 0.0  # nothing stepped


def test_a_message_of_the_wrong_type_is_refused(monkeypatch) -> None:
    plan = _plan("panda_mobile", True, False, True)
    assert plan is not None
    from openral_cfg.contracts.messages import KernelStatus

    original = ObjectDetector.detect
    monkeypatch.setattr(ObjectDetector, "detect",
                        lambda self, img, seg: KernelStatus(img.stamp, "ok", ""))
    out = run_plan(plan, RunSettings(robots_dir=ROBOTS, scenes_dir=SCENES, duration_s=1.0))
    assert original is not None
    assert out.exit_code == 1 and [d.code for d in out.diagnostics] == ["OR506"]
    assert "Detection2DArray" in out.diagnostics[0].message


def test_a_plan_edited_to_drop_a_subscription_fails_before_anything_runs() -> None:
    plan = _plan("panda_mobile", False, True, False)
    assert plan is not None
    nodes = []
    for n in plan.components:
        if n.kind == "safety_kernel":
            n = n.model_copy(update={"subscribes": tuple(
                t for t in n.subscribes if t != "/openral/joint_states")})
        nodes.append(n)
    edited = seal(plan.model_copy(update={"components": tuple(nodes)}))
    # run: verification refuses it (the declared topics differ from the params) ...
    out = run_plan(edited, RunSettings(robots_dir=ROBOTS, scenes_dir=SCENES, duration_s=0.5))
    assert out.exit_code == 1 and out.report is None
    assert "OR502" in {d.code for d in out.diagnostics}
    # ... and without verification the kernel itself cannot open the port (OR507).
    ctx = RuntimeContext(bus=Bus(), seed=0, robots_dir=ROBOTS, scenes_dir=SCENES,
                         plan_hash=edited.plan_hash)
    with pytest.raises(executor_mod.BuildError) as err:
        executor_mod.build(edited, ctx)
    assert err.value.code == "OR507" and "/openral/joint_states" in str(err.value)


def test_make_node_ports_come_from_params() -> None:
    plan = _plan("panda_mobile", True, True, True)
    assert plan is not None
    kernel = plan.component("safety_kernel")
    assert kernel is not None
    node = make_node("safety_kernel", kernel.typed(SafetyKernelParams))
    assert node.subscribes == kernel.subscribes
    assert "/openral/world_voxels" in node.subscribes
