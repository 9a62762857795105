"""The DDS bus under the ports (transport/dds_bus.py), over loopback on a leased domain:
it delivers decoded in-process messages, drops every sample of a second writer on a
single-publisher topic and holds that topic from then on (the simulator takes commands
from the kernel only), names that writer by its GUID, and sends the
process's whole /tf_static set in each sample. Every wait is bounded."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from openral_cfg.compiler.plan import RuntimePlan
from openral_cfg.compose import compile_robot
from openral_cfg.contracts.messages import JointCommand, TFMessage, TransformStamped
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.transport.dds import DdsTransport, lease_domain_id, loopback_config, wait_until
from openral_cfg.transport.dds_bus import DdsBus
from openral_cfg.wire import convert as wire

ROOT = Path(__file__).resolve().parents[2]
CMD = "/openral/kernel/joint_command"


@pytest.fixture(scope="module")
def plan() -> RuntimePlan:
    compiled = compile_robot("panda_mobile", ROOT / "robots", LaunchOptions(),
                             scene_given=False, scenes_dir=ROOT / "scenes", require_scene=True)
    assert compiled.plan is not None
    return compiled.plan


@pytest.fixture
def transport():
    lease = lease_domain_id()
    try:
        yield DdsTransport(lease.domain_id, config=loopback_config())
    finally:
        lease.release()


def _command(i: int) -> JointCommand:
    return JointCommand(stamp=0.02 * i, names=("panda_joint1", "panda_joint2"),
                        positions=np.array([0.1 * i, -0.5]), source="safety_kernel")


def test_commands_arrive_decoded_until_a_second_writer_appears(plan: RuntimePlan,
                                                               transport: DdsTransport) -> None:
    sim_bus = DdsBus(transport, plan)
    sub = sim_bus.subscribe(CMD, "mujoco_sim")
    kernel_type, _ = wire.encode(_command(0))
    kernel = transport.publisher(CMD, kernel_type)
    assert wait_until(lambda: kernel.matched() > 0, 10)
    got: list[JointCommand] = []

    def pumped(n: int) -> bool:
        sim_bus.pump()
        got.extend(sub.drain())
        return len(got) >= n

    kernel.publish(wire.encode(_command(1))[1])
    assert wait_until(lambda: pumped(1), 10)
    assert got[0].names == ("panda_joint1", "panda_joint2")
    np.testing.assert_allclose(got[0].positions, [0.1, -0.5])
    assert abs(got[0].stamp - 0.02) < 1e-9 and sim_bus.foreign_writers == []
    # Something else on the domain starts writing the kernel's output topic.
    intruder = transport.publisher(CMD, kernel_type)
    assert wait_until(lambda: sim_bus.readers()[0].matched() == 2, 10)
    intruder.publish(wire.encode(_command(9))[1])
    kernel.publish(wire.encode(_command(2))[1])
    wait_until(lambda: pumped(3), 1.0)  # nothing may arrive: bounded, then look
    sim_bus.pump()
    assert len(got) == 1
    assert sim_bus.foreign_writers == [{"topic": CMD, "guid": str(intruder.writer.guid),
                                        "first_seen_t": 0.0, "dropped": 1}]


def test_tf_static_sample_carries_every_static_frame(plan: RuntimePlan,
                                                     transport: DdsTransport) -> None:
    bus = DdsBus(transport, plan)
    bus.open_writer("/tf_static")
    late = transport.subscriber("/tf_static", "tf2_msgs/msg/TFMessage")
    assert wait_until(lambda: late.matched() > 0, 10)
    eye = np.eye(4)
    bus.publish("/tf_static", TFMessage(0.0, (TransformStamped(0.0, "map", "odom", eye),)))
    bus.publish("/tf_static", TFMessage(0.0, (TransformStamped(0.0, "base_link", "cam", eye),)))
    got: list = []
    # Depth 1 on both sides: the reader may hold only the newest sample, which must
    # therefore carry both frames.
    assert wait_until(lambda: bool(got.extend(late.take()) or
                                   (got and len(got[-1].transforms) == 2)), 10)
    assert sorted(t.child_frame_id for t in got[-1].transforms) == ["cam", "odom"]


def test_a_sample_is_delivered_at_its_tick_not_before(plan: RuntimePlan,
                                                      transport: DdsTransport) -> None:
    """The run-ahead (transport/lockstep.py): a writer may be ahead of its reader, so the
    reader's bus delivers before tick k exactly the samples stamped up to t_k; a later
    one is taken off the DDS reader (its history free again) and kept for later."""
    sim_bus = DdsBus(transport, plan)
    sub = sim_bus.subscribe(CMD, "mujoco_sim")
    kernel_type, _ = wire.encode(_command(0))
    kernel = transport.publisher(CMD, kernel_type)
    assert wait_until(lambda: kernel.matched() > 0, 10)
    for i in (1, 2, 3):  # written at ticks 1, 2, 3 of 50 Hz
        kernel.publish(wire.encode(_command(i))[1], round(0.02 * i * 1e9))
    taken = [0]
    assert wait_until(lambda: bool(taken.__setitem__(0, taken[0] + sim_bus.take()))
                      or taken[0] >= 3, 10)
    assert sim_bus.readers()[0].take_with_writers() == []  # nothing left in DDS
    sim_bus.pump(upto=0.0)
    assert sub.drain() == [] and sim_bus.received == {}
    sim_bus.pump(upto=0.04)  # tick 2: the samples of ticks 1 and 2, in order
    got = sub.drain()
    assert [round(c.stamp, 3) for c in got] == [0.02, 0.04]
    assert sim_bus.received == {CMD: 2} and sim_bus.latest(CMD).stamp == got[-1].stamp
    sim_bus.pump(upto=0.06)
    assert [round(c.stamp, 3) for c in sub.drain()] == [0.06]
    sim_bus.pump()  # no bound: everything (nothing left)
    assert sub.drain() == []


def test_a_process_writing_more_than_its_share_in_a_tick_is_refused(
        plan: RuntimePlan, transport: DdsTransport) -> None:
    """The lockstep's bound on every reader's history assumes at most ``per_tick`` samples
    of a topic from a process in one tick: the next one raises (the component faults)."""
    bus = DdsBus(transport, plan)
    bus.per_tick = {CMD: 1}
    bus.new_tick()
    bus.publish(CMD, _command(1))
    with pytest.raises(RuntimeError, match="sample 2 in one tick"):
        bus.publish(CMD, _command(2))
    bus.new_tick()
    bus.publish(CMD, _command(3))  # a new tick: its own share
    assert bus.published == {CMD: 2}
