"""The kernel's decision through its public, pure API: typed reasons, purity."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest

from openral_cfg.compose import compile_robot
from openral_cfg.contracts.messages import JointCommand, JointState, VoxelGrid
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.safety.decide import STATE_MAX_AGE_S, Inputs, KernelModel, Memory, Reason, decide
from openral_cfg.safety.params import SafetyKernelParams

ROBOTS = Path(__file__).resolve().parents[2] / "robots"
HOME = {"panda_joint2": -0.785, "panda_joint4": -2.356, "panda_joint6": 1.571,
        "panda_joint7": 0.785, "panda_finger_joint1": 0.04, "panda_finger_joint2": 0.04}


@functools.cache
def model(world: bool) -> KernelModel:
    plan = compile_robot("panda_mobile", ROBOTS, LaunchOptions(enable_octomap=world)).plan
    assert plan is not None
    node = plan.component("safety_kernel")
    assert node is not None
    return KernelModel.from_params(node.typed(SafetyKernelParams))


def home(m: KernelModel) -> np.ndarray:
    return np.array([HOME.get(n, 0.0) for n in m.tree.movable_names])


def state(m: KernelModel, t: float, q: np.ndarray | None = None) -> JointState:
    q = home(m) if q is None else q
    return JointState(t, m.tree.movable_names, q, np.zeros_like(q))


def cmd(m: KernelModel, t: float, q: np.ndarray | None = None,
        names: tuple[str, ...] | None = None) -> JointCommand:
    return JointCommand(t, names or m.tree.movable_names, home(m) if q is None else q, "test")


def grid(t: float, occ: np.ndarray | None = None) -> VoxelGrid:
    occ = np.zeros((40, 40, 48), np.uint8) if occ is None else occ
    return VoxelGrid(stamp=t, frame_id="base_link", origin=np.array([-0.4, -1.0, -0.1]),
                     resolution=0.05, size=occ.shape, occupancy=occ)  # type: ignore[arg-type]


@pytest.mark.parametrize(("inputs", "reason", "kind"), [
    (lambda m: Inputs(0.0, None, (cmd(m, 0.0),)), Reason.MISSING, "nan"),
    (lambda m: Inputs(1.0, state(m, 1.0 - STATE_MAX_AGE_S - 0.01), (cmd(m, 1.0),)),
     Reason.STALE, "nan"),
    (lambda m: Inputs(0.0, state(m, 0.5), (cmd(m, 0.0),)), Reason.STALE, "nan"),  # future
    (lambda m: Inputs(0.0, state(m, 0.0, np.full(m.n, np.nan)), (cmd(m, 0.0),)),
     Reason.NON_FINITE, "nan"),
    (lambda m: Inputs(0.0, state(m, 0.0), (cmd(m, 0.0, np.array([0.1]), ("nope",)),)),
     Reason.UNKNOWN_JOINT, "envelope"),
    (lambda m: Inputs(0.0, state(m, 0.0), (cmd(m, 0.0, np.full(m.n, np.inf)),)),
     Reason.NON_FINITE, "nan"),
], ids=["missing", "stale", "future", "nan-state", "unknown-joint", "inf-command"])
def test_fail_closed_reasons(inputs, reason: Reason, kind: str) -> None:
    m = model(False)
    v = decide(m, Memory.initial(m), inputs(m))
    assert v.forward is None and v.estop is None
    assert [(f.outcome, f.reason, f.kind) for f in v.findings] == [("rejected", reason, kind)]
    assert v.counts == (kind,)


def test_world_voxel_input_reasons() -> None:
    m = model(True)
    mem = Memory.initial(m)
    s = state(m, 1.0)
    cases = [
        (Inputs(1.0, s, (cmd(m, 1.0),), None, np.eye(4)), Reason.NO_GRID, "no_grid"),
        (Inputs(1.0, s, (cmd(m, 1.0),), grid(1.0 - 2 * m.params.posture.world_voxel_deadline_s),
                np.eye(4)), Reason.STALE, "stale"),
        (Inputs(1.0, s, (cmd(m, 1.0),), grid(1.0), None), Reason.TF_MISSING, "tf"),
    ]
    for inputs, reason, kind in cases:
        (finding,) = decide(m, mem, inputs).findings
        assert (finding.reason, finding.kind) == (reason, kind)
    ok = decide(m, mem, Inputs(1.0, s, (cmd(m, 1.0),), grid(1.0), np.eye(4)))
    assert ok.forward is not None and ok.findings == ()


def test_speed_and_position_limits_are_distinct_reasons_and_latch() -> None:
    m = model(False)
    q = home(m)
    fast = q.copy()
    fast[m.tree.column("panda_joint1")] += 10 * m.max_step[m.tree.column("panda_joint1")]
    v = decide(m, Memory.initial(m), Inputs(0.0, state(m, 0.0), (cmd(m, 0.0, fast),)))
    assert v.estop is not None and v.estop.reason is Reason.SPEED and v.estop.kind == "envelope"
    assert v.estop.links == ("panda_joint1",)
    # Latched: the next, harmless command is not forwarded.
    again = decide(m, v.memory, Inputs(0.02, state(m, 0.02), (cmd(m, 0.02),)))
    assert again.forward is None and again.counts == ("estopped",)
    # reset() clears the latch.
    assert decide(m, v.memory.reset(), Inputs(0.02, state(m, 0.02),
                                              (cmd(m, 0.02),))).forward is not None
    far = q.copy()
    far[m.tree.column("panda_joint4")] = 5.0  # beyond its limit
    v = decide(m, Memory.initial(m), Inputs(0.0, state(m, 0.0), (cmd(m, 0.0, far),)))
    assert v.estop is not None and v.estop.reason is Reason.ENVELOPE


def test_only_the_newest_command_of_a_tick_is_a_candidate() -> None:
    m = model(False)
    v = decide(m, Memory.initial(m), Inputs(0.0, state(m, 0.0),
                                           tuple(cmd(m, 0.0) for _ in range(4))))
    assert v.counts == ("superseded",) * 3 and v.forward is not None


def test_decide_is_pure() -> None:
    m = model(False)
    mem = Memory.initial(m)
    ref, commanded = mem.ref.copy(), mem.commanded.copy()
    c = cmd(m, 0.0)
    positions = c.positions.copy()
    v1 = decide(m, mem, Inputs(0.0, state(m, 0.0), (c,)))
    v2 = decide(m, mem, Inputs(0.0, state(m, 0.0), (c,)))
    np.testing.assert_array_equal(mem.ref, ref)
    np.testing.assert_array_equal(mem.commanded, commanded)
    np.testing.assert_array_equal(c.positions, positions)
    assert v1.forward is not None and v2.forward is not None
    np.testing.assert_array_equal(v1.forward.positions, v2.forward.positions)
    assert v1.forward.positions is not c.positions  # the kernel's own copy
    assert v1.memory.commanded.all() and not mem.commanded.any()
