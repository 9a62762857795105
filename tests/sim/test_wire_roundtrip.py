"""Every message of a real run round-trips through its topic's ROS 2 type and CDR.

The main run's configuration (octomap, detector, kernel check off) and the one with the
world voxel check on, each for 1.2 s of sim time: a bus tap encodes every message to
the plan's declared type, serialises it to CDR, deserialises it, checks the bytes
re-serialise identically, decodes it and compares it with the original."""

from __future__ import annotations

from collections import Counter
from typing import Any

import pytest
from conftest import ROBOTS, SCENES

from openral_cfg import msgs
from openral_cfg import topics as T
from openral_cfg.compose import compile_robot
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.runtime.bus import Bus
from openral_cfg.runtime.component import RuntimeContext
from openral_cfg.runtime.executor import build
from openral_cfg.safety.verification import PlanVerification
from openral_cfg.trust import verify_for_run
from openral_cfg.wire import convert as wire

pytestmark = pytest.mark.sim


def _round_trip_run(options: LaunchOptions, duration: float, until: str | None = None
                    ) -> tuple[Any, Counter[str], Bus, list[str]]:
    """Run the plan with a tap that round-trips every message; stop at ``duration`` or
    once a message has been seen on ``until``."""
    plan = compile_robot("panda_mobile", ROBOTS, options).plan
    assert plan is not None
    token = verify_for_run(plan, ROBOTS)
    assert isinstance(token, PlanVerification)
    declared = {t.name: t.msg_type for t in plan.topics}
    ctx_wire = wire.wire_context(plan)
    problems: list[str] = []
    counts: Counter[str] = Counter()

    def tap(topic: str, msg: Any) -> None:
        msg_type, ros = wire.encode(msg, ctx_wire.of(topic))
        assert msg_type == declared[topic], (topic, msg_type)
        data = msgs.serialize(ros, msg_type)
        back = msgs.deserialize(data, msg_type)
        assert msgs.serialize(back, msg_type) == data
        problems.extend(wire.same(msg, wire.decode(msg_type, back, ctx_wire.of(topic)),
                                  topic))
        counts[topic] += 1

    bus = Bus()
    bus.add_tap(tap)
    ctx = RuntimeContext(bus=bus, seed=0, robots_dir=ROBOTS, scenes_dir=SCENES,
                         plan_hash=plan.plan_hash, verification=token)
    with build(plan, ctx) as ex:
        result = ex.run(duration, None if until is None else lambda t: counts[until] > 0)
    assert result.ok, result.fault
    return plan, counts, bus, problems


@pytest.mark.parametrize("kernel_check", [False, True], ids=["check-off", "check-on"])
def test_every_message_of_a_run_round_trips_through_cdr(kernel_check: bool) -> None:
    options = LaunchOptions(enable_octomap=True, enable_octomap_kernel_check=kernel_check,
                            enable_object_detector=True)
    plan, counts, bus, problems = _round_trip_run(options, 1.2)
    declared = {t.name: t.msg_type for t in plan.topics}
    assert problems == []
    # Every topic of the plan that carried anything was checked, and every type is there
    # (RGB cameras nobody reads are not rendered, so their topics stay silent).
    assert set(counts) == {t.name for t in plan.topics if bus.count(t.name)}
    assert {declared[t] for t in counts} == set(declared.values())
    # /tf_static: map -> odom (mujoco_sim) and the mounts welded to the base (bridge).
    assert counts["/openral/octomap/octree"] >= 3 and counts["/tf_static"] == 2
    assert counts["/openral/perception/objects"] >= 3


def test_every_message_of_a_grab_up_to_its_grasp_declaration_round_trips() -> None:
    """The grab with the voxel check on from the clear start (the plan with the grasp
    exclusion): every message until the controller's first grasp declaration, which must
    come (about 4.4 s sim), round-trips too, and so do the kernel's grasp statuses."""
    options = LaunchOptions(enable_octomap=True, enable_octomap_kernel_check=True,
                            enable_object_detector=True, grab="mug", start="clear")
    plan, counts, _bus, problems = _round_trip_run(options, 8.0, until=T.GRASP)
    declared = {t.name: t.msg_type for t in plan.topics}
    assert problems == []
    assert counts[T.GRASP] == 1 and declared[T.GRASP] == T.GRASP_DECLARATION_MSG
    assert {declared[t] for t in counts} == set(declared.values())
