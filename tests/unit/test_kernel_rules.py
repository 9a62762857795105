"""The kernel decision's remaining rules, each written down because mutation testing
(benchmarks/mutation.py) showed no test would notice it changing: the exact text of every
finding and grasp event (what an operator reads in a status or a bag), equality edges in
float, how many voxel checks a tick runs, the model's flags from a forged posture, and
robots with no, one or no testable pairs of capsules."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from test_kernel_edges import (
    DECL,
    MARGIN_M,
    RES,
    _bad,
    _beyond,
    _grab_inputs,
    _granted,
    _hand_cell,
    _mug,
    _stopped_on_the_hand,
    col,
    empty_grid,
    home,
    jc,
    js,
    model,
    one_cell,
    only,
)

from openral_cfg.contracts.messages import GraspDeclaration, JointCommand, JointState
from openral_cfg.model.collision import capsule_pair_clearance
from openral_cfg.model.kinematics import CapsuleSet
from openral_cfg.safety.decide import GraspReason, Inputs, Memory, Reason, decide

WRAP = ("no usable joint state (none yet, older than 0.1 s, NaN, unknown or missing joints): "
        "the configuration is unknown ({})")


def _details(m, inputs, memory=None):
    v = decide(m, memory or Memory.initial(m), inputs)
    return [(f.outcome, f.reason, f.detail) for f in v.findings]


def test_every_finding_says_exactly_what_happened() -> None:
    m, w = model(), model(world=True)
    q = home(m)
    j4 = col(m, "panda_joint4")
    fast = q.copy()
    fast[col(m, "panda_joint2")] += 0.03  # from -0.785 (a non-zero reference)
    past = q.copy()
    past[j4] = 0.0
    bad_tf = np.eye(4)
    bad_tf[0, 3] = math.nan
    cases = [
        (m, Inputs(1.0, None, (jc(m, 1.0, q),)),
         ("rejected", Reason.MISSING, WRAP.format("no joint state received yet"))),
        (m, Inputs(1.0, js(m, 0.5, q), (jc(m, 1.0, q),)),
         ("rejected", Reason.STALE, WRAP.format(
             "joint state stamp 0.500 is not within 0.1 s before now (1.000)"))),
        (m, Inputs(1.0, JointState(1.0, ("nope",), np.zeros(1), np.zeros(1)), (jc(m, 1.0, q),)),
         ("rejected", Reason.UNKNOWN_JOINT,
          WRAP.format("joint state names a joint the kernel does not know"))),
        (m, Inputs(1.0, js(m, 1.0, _bad(q, 3, math.nan)), (jc(m, 1.0, q),)),
         ("rejected", Reason.NON_FINITE,
          WRAP.format("joint state has a NaN/inf or a length mismatch"))),
        (m, Inputs(1.0, js(m, 1.0, q),
                   (JointCommand(1.0, ("nope", "panda_joint1"), np.zeros(2), "t"),)),
         ("rejected", Reason.UNKNOWN_JOINT,
          "command names no joint, or one the kernel does not know: ['nope']")),
        (m, Inputs(1.0, js(m, 1.0, q), (jc(m, 1.0, _bad(q, 3, math.nan)),)),
         ("rejected", Reason.NON_FINITE,
          "command has a NaN/inf or a length that mismatches its names")),
        (w, Inputs(1.0, js(m, 1.0, q), (jc(m, 1.0, q),), None, np.eye(4)),
         ("rejected", Reason.NO_GRID, "no voxel grid received yet")),
        (w, Inputs(1.0, js(m, 1.0, q), (jc(m, 1.0, q),),
                   empty_grid(1.0, status="empty", detail="nothing seen"), np.eye(4)),
         ("rejected", Reason.NO_GRID, "voxel grid is empty: nothing seen")),
        (w, Inputs(1.0, js(m, 1.0, q), (jc(m, 1.0, q),),
                   empty_grid(1.0, status="over_capacity", detail="too big"), np.eye(4)),
         ("rejected", Reason.OVER_CAPACITY, "voxel grid unusable (over_capacity, 64 cells): "
          "too big")),
        (w, Inputs(3.0, js(m, 3.0, q), (jc(m, 3.0, q),), empty_grid(1.5), np.eye(4)),
         ("rejected", Reason.STALE, "voxel grid is 1.500 s old (deadline 1.0 s)")),
        (w, Inputs(1.0, js(m, 1.0, q), (jc(m, 1.0, q),), empty_grid(1.0, resolution=0.0),
                   np.eye(4)),
         ("rejected", Reason.NON_FINITE, "voxel grid geometry is not finite or inconsistent")),
        (w, Inputs(1.0, js(m, 1.0, q), (jc(m, 1.0, q),), empty_grid(1.0, frame_id="cam"), None),
         ("rejected", Reason.TF_MISSING, "no transform base_link -> cam")),
        (w, Inputs(1.0, js(m, 1.0, q), (jc(m, 1.0, q),), empty_grid(1.0, frame_id="cam"),
                   bad_tf),
         ("rejected", Reason.NON_FINITE, "transform base_link -> cam is not finite")),
        (m, Inputs(1.0, js(m, 1.0, q), (jc(m, 1.0, fast),)),
         ("estop", Reason.SPEED, "panda_joint2 would move at 1.500/s > 1.087/s")),
        (m, Inputs(1.0, js(m, 1.0, q), (jc(m, 1.0, past),)),
         ("estop", Reason.ENVELOPE, "panda_joint4=0.0000 outside [-3.0718, -0.0698]")),
        (m, Inputs(1.0, js(m, 1.0, past)),
         ("estop", Reason.ENVELOPE, "measured panda_joint4=0.0000 outside [-3.0718, -0.0698]")),
        (m, Inputs(1.0, js(m, 1.0, home(m, panda_joint4=-3.0, panda_joint6=0.5))),
         ("estop", Reason.SELF_COLLISION,
          "panda_link2 and panda_link7 overlap at the measured configuration")),
    ]
    for mm, inputs, want in cases:
        assert _details(mm, inputs) == [want]
    # The world voxel hit, measured and commanded: a cell beyond the end of the hand's
    # capsule (radius 4.45 cm; beyond link7's end the cell would now be nearest a finger).
    reach = 0.0445 + MARGIN_M + math.sqrt(3) / 2 * 0.05
    g = one_cell(0.0, _beyond(w, q, "panda_hand", True, reach - 0.0005))
    assert _details(w, Inputs(0.0, js(m, 0.0, q), (), g, np.eye(4))) == [
        ("estop", Reason.WORLD_VOXEL, "panda_hand within 0.02 m of occupied cell (0, 0, 0) "
         "at the measured configuration")]
    # With a command in the same tick (both configurations in one batch): still measured.
    assert _details(w, Inputs(0.0, js(m, 0.0, q), (jc(m, 0.0, q),), g, np.eye(4))) == [
        ("estop", Reason.WORLD_VOXEL, "panda_hand within 0.02 m of occupied cell (0, 0, 0) "
         "at the measured configuration")]
    back = q.copy()
    # Joint1 swings the hand's end off the cell (joint4 moves it across the hand's axis,
    # where 0.02 rad changes its distance by less than 0.1 mm).
    back[col(m, "panda_joint1")] += 0.02
    assert _details(w, Inputs(0.0, js(m, 0.0, back), (jc(m, 0.0, q),), g, np.eye(4))) == [
        ("estop", Reason.WORLD_VOXEL, "panda_hand within 0.02 m of occupied cell (0, 0, 0) "
         "at the commanded configuration")]


def _fold(m) -> float:
    """panda_joint6 (joint4 at -3.0) where the arm starts touching itself."""
    def clearance(j6: float) -> float:
        s, e = m.capsules.segments(m.tree.link_poses(home(m, panda_joint4=-3.0,
                                                          panda_joint6=j6)))
        return float(capsule_pair_clearance(s, e, m.capsules.radius, m.pair_i,
                                            m.pair_j).min())
    lo, hi = 0.5, 1.571
    for _ in range(40):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if clearance(mid) < 0 else (lo, mid)
    return hi


def test_self_collision_at_the_commanded_configuration_of_a_partial_command() -> None:
    """Never commanded since start: a command naming joint6 alone is checked with every
    other joint where it is measured (joint4 folded), and names both links in order."""
    m = model()
    j6 = _fold(m)
    measured = home(m, panda_joint4=-3.0, panda_joint6=j6 + 0.005)
    c = JointCommand(0.0, ("panda_joint6",), np.array([j6 - 0.005]), "t")
    v = decide(m, Memory.initial(m), Inputs(0.0, js(m, 0.0, measured), (c,)))
    assert v.forward is None and only(v) == ("estop", Reason.SELF_COLLISION)
    assert v.estop.detail.endswith("overlap at the commanded configuration")
    a, b = v.estop.links
    assert v.estop.detail.startswith(f"{a} and {b} ") and a != b
    assert v.estop.min_distance_m < 0 and v.counts == ("self",)


def test_every_grasp_event_says_what_became_of_the_declaration() -> None:
    m = model(grab=True)
    occ, cell = _hand_cell(m, home(m))
    t = 10.0
    withdraw = GraspDeclaration(t, 7, "mug", active=False, source="t")
    cases = [
        (_mug(cell, seen=t), DECL, (GraspReason.ACCEPTED, 7, "grasp of track 7 (mug) granted")),
        (_mug(cell, seen=t), withdraw,
         (GraspReason.WITHDRAWN, 7, "the controller withdrew its grasp")),
        (None, DECL, (GraspReason.NO_TRACK, 7, "world_state has no track 7")),
        (replace(_mug(cell, seen=t), label="bowl"), DECL,
         (GraspReason.LABEL_MISMATCH, 7, "track 7 is a 'bowl', not a 'mug'")),
        (_mug(cell, seen=t - 2.5), DECL,
         (GraspReason.TRACK_STALE, 7, "track 7 last seen 2.500 s ago (max 2.0 s)")),
        (_mug(cell * np.nan, seen=t), DECL,
         (GraspReason.TRACK_INVALID, 7, "track 7 has no finite box")),
    ]
    for obj, decl, want in cases:
        v = decide(m, Memory.initial(m), _grab_inputs(m, t, occ, obj, decl))
        assert [(e.reason, e.track_id, e.detail) for e in v.grasp_events] == [want]
        assert v.grasp_events[0].granted is (want[0] is GraspReason.ACCEPTED)
    v = decide(m, Memory.initial(m), _grab_inputs(m, t, occ, _mug(cell, seen=t), DECL))
    late = decide(m, v.memory, _grab_inputs(m, t + 31.0, occ, None))
    assert [(e.reason, e.track_id, e.detail) for e in late.grasp_events] == [
        (GraspReason.EXPIRED, 7, "grasp of track 7 expired after 30.0 s")]


def test_no_tracks_message_at_all_means_no_track() -> None:
    m = model(grab=True)
    occ, _ = _hand_cell(m, home(m))
    inputs = replace(_grab_inputs(m, 0.0, occ, None, DECL), tracks=None)
    v = decide(m, Memory.initial(m), inputs)
    assert [e.reason for e in v.grasp_events] == [GraspReason.NO_TRACK]


# -- edges that are exact in float --------------------------------------------------------

def test_edges_are_inclusive_exactly() -> None:
    """t - stamp equal to the limit in float: 0.1 - 0.0 == 0.1, 1.0 - 0.0 == 1.0,
    0.0 - 0.02 == -0.02 (one period ahead), 40.0 - 10.0 == 30.0, 10.0 - 8.0 == 2.0."""
    m, w = model(), model(world=True)
    q = home(m)
    v = decide(m, Memory.initial(m), Inputs(0.1, js(m, 0.0, q), (jc(m, 0.1, q),)))
    assert v.forward is not None
    for now, stamp in ((1.0, 0.0), (0.0, 0.02)):
        v = decide(w, Memory.initial(w), Inputs(now, js(m, now, q), (jc(m, now, q),),
                                                empty_grid(stamp), np.eye(4)))
        assert v.forward is not None, (now, stamp)
    g = model(grab=True)
    occ, cell = _hand_cell(g, home(g))
    v = decide(g, Memory.initial(g), _grab_inputs(g, 10.0, occ, _mug(cell, seen=8.0), DECL))
    assert [e.reason for e in v.grasp_events] == [GraspReason.ACCEPTED]
    assert v.memory.grasp is not None and v.memory.grasp.since == 10.0
    alive = decide(g, v.memory, _grab_inputs(g, 40.0, occ, None))
    assert _granted(alive) and alive.grasp_events == ()
    assert _stopped_on_the_hand(decide(g, v.memory, _grab_inputs(g, 40.02, occ, None)))


@pytest.mark.parametrize("side", ["lo", "hi"])
def test_a_measured_joint_exactly_at_limit_plus_slack_is_tolerated(side: str) -> None:
    m = model()
    i = col(m, "panda_joint1")
    q = home(m)
    q[i] = m.lo[i] - m.slack[i] if side == "lo" else m.hi[i] + m.slack[i]
    assert decide(m, Memory.initial(m), Inputs(0.0, js(m, 0.0, q))).findings == ()


# -- the model's flags from its posture ----------------------------------------------------

def _with_posture(m, **update):
    p = m.params
    return type(m).from_params(p.model_copy(update={"posture": p.posture.model_copy(
        update=update)}))


def test_the_model_checks_voxels_only_when_enabled_and_listed() -> None:
    w = model(world=True)
    assert w.world and not w.grasp and not w.hand.any()
    assert not _with_posture(w, world_voxel_enabled=False).world
    assert not _with_posture(w, checks=("envelope", "self_collision")).world
    b = model()
    assert not _with_posture(b, world_voxel_enabled=True).world
    hand = ("panda_hand", "panda_link7")
    forged = _with_posture(b, grasp_exclusion=True, grasp_links=hand)
    assert not forged.grasp and not forged.hand.any()  # never without world_voxel
    assert not _with_posture(w, grasp_links=hand).grasp  # links without the exclusion
    assert not _with_posture(w, grasp_exclusion=True).grasp  # the exclusion without links
    on = _with_posture(w, grasp_exclusion=True, grasp_links=hand)
    assert on.grasp and on.hand.dtype == bool
    assert [link for link, h in zip(on.capsules.links, on.hand, strict=True) if h] == [
        "panda_link7", "panda_hand"]


def test_memory_starts_with_nothing_commanded_and_reset_clears_the_latch() -> None:
    m = model()
    mem = Memory.initial(m)
    assert mem.commanded.dtype == bool and not mem.commanded.any() and mem.estop is None
    fast = home(m)
    fast[col(m, "panda_joint1")] += 0.5
    v = decide(m, mem, Inputs(0.0, js(m, 0.0, home(m)), (jc(m, 0.0, fast),)))
    assert v.memory.estop is not None
    r = v.memory.reset()
    assert r.estop is None and r.grasp is None and not r.commanded.any()


def test_a_model_without_the_exclusion_ignores_map_from_grid() -> None:
    w = model(world=True)
    q = home(w)
    v = decide(w, Memory.initial(w), Inputs(0.0, js(w, 0.0, q), (jc(w, 0.0, q),),
                                            empty_grid(0.0), np.eye(4), map_from_grid=np.eye(4)))
    assert v.forward is not None and v.exclusion_checks == 0


def test_the_forwarded_command_is_a_float_copy_without_a_source() -> None:
    m = model()
    q = home(m)
    c = JointCommand(0.0, ("mobilebase0_joint_mobile_forward",), np.array([0]), "task")
    v = decide(m, Memory.initial(m), Inputs(0.0, js(m, 0.0, q), (c,)))
    assert v.forward is not None and v.forward.source == ""
    assert v.forward.positions.dtype == np.float64


def test_a_state_that_leaves_out_a_joint_is_unusable() -> None:
    """A joint a state does not name has no measured position: read as 0.0 it would pose
    the arm where it is not, and bound a base command's step from a made-up origin. Such
    a state is unusable: every command is refused with the joints named, and nothing is
    checked at a made-up configuration (panda_joint4 at 0.0 is past its limit: no E-stop
    for it). The base joints are no exception."""
    m = model()
    q = home(m)
    names = m.tree.movable_names
    for left_out in ("panda_joint4", "panda_finger_joint2", "mobilebase0_joint_mobile_forward"):
        keep = [i for i, n in enumerate(names) if n != left_out]
        s = JointState(0.0, tuple(names[i] for i in keep), q[keep], np.zeros(len(keep)))
        inputs = Inputs(0.0, s, (jc(m, 0.0, q),))
        assert _details(m, inputs) == [
            ("rejected", Reason.INCOMPLETE, WRAP.format(f"joint state leaves out {left_out}"))]
        v = decide(m, Memory.initial(m), inputs)
        assert v.forward is None and v.estop is None
    arm = [i for i, n in enumerate(names) if not n.startswith("mobilebase0")]
    s = JointState(0.0, tuple(names[i] for i in arm), q[arm], np.zeros(len(arm)))
    far = JointCommand(0.0, ("mobilebase0_joint_mobile_forward",), np.array([1.0]), "t")
    assert _details(m, Inputs(0.0, s, (far,))) == [("rejected", Reason.INCOMPLETE, WRAP.format(
        "joint state leaves out mobilebase0_joint_mobile_forward, mobilebase0_joint_mobile_side,"
        " mobilebase0_joint_mobile_yaw"))]
    whole = JointState(0.0, names, q, np.zeros(len(names)))
    assert decide(m, Memory.initial(m), Inputs(0.0, whole, (jc(m, 0.0, q),))).forward is not None


# -- how many checks a tick runs, and which commands of a tick count -----------------------

def test_one_voxel_check_per_configuration_per_tick() -> None:
    """With a grant: a tick with a command checks two configurations (measured and
    commanded, batched), a tick without one checks the measured one; each is one
    exclusion check."""
    m = model(grab=True)
    occ, cell = _hand_cell(m, home(m))
    v = decide(m, Memory.initial(m), _grab_inputs(m, 0.0, occ, _mug(cell), DECL))
    assert _granted(v) and v.exclusion_checks == 2
    idle = replace(_grab_inputs(m, 0.02, occ, None), commands=())
    assert decide(m, v.memory, idle).exclusion_checks == 1


def test_an_older_command_of_the_same_tick_is_never_judged() -> None:
    m = model()
    q = home(m)
    nan = jc(m, 0.0, _bad(q, 3, math.nan))
    v = decide(m, Memory.initial(m), Inputs(0.0, js(m, 0.0, q), (nan, jc(m, 0.0, q))))
    assert v.forward is not None and v.findings == () and v.counts == ("superseded",)


def test_a_bad_state_is_not_checked_against_the_world_either() -> None:
    """A NaN state: nothing is checked (not even at a made-up zero configuration, where
    this grid has a cell at link7)."""
    w = model(world=True)
    zero = np.zeros(w.n)
    reach = 0.08 + MARGIN_M + math.sqrt(3) / 2 * 0.05
    g = one_cell(0.0, _beyond(w, zero, "panda_link7", True, reach - 0.0005))
    bad = _bad(zero, col(w, "panda_joint1"), math.nan)
    assert decide(w, Memory.initial(w), Inputs(0.0, js(w, 0.0, bad), (), g,
                                               np.eye(4))).findings == ()
    # The same grid with a good zero state: the measured check trips (the cell is real;
    # the envelope check is left out here since joint4's range excludes 0, and the self
    # check since at joint6 = 0 the hand's capsule overlaps link5's, which it would report
    # first).
    noenv = replace(w, checks=frozenset({"world_voxel"}))
    assert only(decide(noenv, Memory.initial(w), Inputs(0.0, js(w, 0.0, zero), (), g,
                                                        np.eye(4)))) == ("estop",
                                                                         Reason.WORLD_VOXEL)
    # And no check at all after an E-stop: the latch stays the only finding.
    latched = Memory.initial(w)
    v = decide(w, latched, Inputs(0.0, js(w, 0.0, zero), (), g, np.eye(4)))
    assert decide(w, v.memory, Inputs(0.02, js(w, 0.02, zero), (), g,
                                      np.eye(4))).findings == ()


def test_the_worse_of_a_body_and_a_hand_hit_is_reported_with_its_cell() -> None:
    """With a grant elsewhere (the split check runs): link1's cell 19.5 mm clear and the
    hand's cell closer. Both are hits; the kernel reports the hand's, with its cell and
    clearance."""
    m = model(grab=True)
    q = home(m)
    occ, _hand = _hand_cell(m, q)
    reach = 0.075 + MARGIN_M + math.sqrt(3) / 2 * RES
    p = _beyond(m, q, "panda_link1", False, 0.075 + 0.01)
    body_idx = tuple(np.floor((p - np.array([-0.4, -1.0, -0.1])) / RES).astype(int))
    elsewhere = _mug(np.array([5.0, 5.0, 5.0]))
    alone = {}
    for name, cells in (("hand", [tuple(np.argwhere(occ)[0])]), ("body", [body_idx])):
        o = np.zeros_like(occ)
        for c in cells:
            o[c] = 1
        v = decide(m, Memory.initial(m), _grab_inputs(m, 0.0, o, elsewhere, DECL))
        assert v.exclusion_checks >= 1 and v.estop is not None
        alone[name] = (v.estop.links, v.estop.cell, v.estop.min_distance_m)
        assert v.estop.cell == cells[0]
    assert alone["hand"][2] < alone["body"][2] < reach
    both = occ.copy()
    both[body_idx] = 1
    v = decide(m, Memory.initial(m), _grab_inputs(m, 0.0, both, elsewhere, DECL))
    assert (v.estop.links, v.estop.cell, v.estop.min_distance_m) == alone["hand"]


def test_a_flat_track_box_is_valid() -> None:
    m = model(grab=True)
    occ, cell = _hand_cell(m, home(m))
    flat = _mug(cell, extent=np.array([0.05, 0.05, 0.0]))
    v = decide(m, Memory.initial(m), _grab_inputs(m, 0.0, occ, flat, DECL))
    assert [e.reason for e in v.grasp_events] == [GraspReason.ACCEPTED]


def test_the_join_keeps_the_fresh_box_low_side() -> None:
    """Granted 0.5 m away; world_state then sees the object (20 cm wide) at the hand's
    cell: the joined box reaches down to the fresh box's low side, so the cell is left
    out."""
    m = model(grab=True)
    occ, cell = _hand_cell(m, home(m))
    far = cell + np.array([0.5, 0.0, 0.0])
    v = decide(m, Memory.initial(m), _grab_inputs(m, 0.0, occ, _mug(far), DECL))
    wide = _mug(cell, seen=0.02, extent=np.array([0.2, 0.2, 0.2]))
    v2 = decide(m, replace(v.memory, estop=None), _grab_inputs(m, 0.02, occ, wide))
    assert _granted(v2)


# -- robots with few capsules, and postures with few checks --------------------------------

def _one_cell_at_link7(m) -> tuple[np.ndarray, object]:
    q = home(m)
    reach = 0.08 + MARGIN_M + math.sqrt(3) / 2 * 0.05
    return q, one_cell(0.0, _beyond(m, q, "panda_link7", True, reach - 0.0005))


def test_no_testable_pairs_still_checks_the_world() -> None:
    w = model(world=True)
    nopairs = replace(w, pair_i=np.zeros(0, np.intp), pair_j=np.zeros(0, np.intp))
    q, g = _one_cell_at_link7(w)
    v = decide(nopairs, Memory.initial(w), Inputs(0.0, js(w, 0.0, q), (jc(w, 0.0, q),), g,
                                                  np.eye(4)))
    assert only(v) == ("estop", Reason.WORLD_VOXEL)
    # ... and a folded arm passes (nothing to test it with).
    fold = home(w, panda_joint4=-3.0, panda_joint6=0.5)
    v = decide(nopairs, Memory.initial(w), Inputs(0.0, js(w, 0.0, fold), (jc(w, 0.0, fold),),
                                                  empty_grid(0.0), np.eye(4)))
    assert v.forward is not None


def test_one_capsule_is_still_checked_and_none_passes() -> None:
    w = model(world=True)
    geoms = [g for g in w.params.collision_geometry if g.link_name == "panda_link7"]
    one = CapsuleSet(geoms, w.tree)
    single = replace(w, capsules=one, edges=w.tree.edges_to(one.links),
                     pair_i=np.zeros(0, np.intp), pair_j=np.zeros(0, np.intp),
                     hand=np.zeros(1, bool))
    q, g = _one_cell_at_link7(w)
    v = decide(single, Memory.initial(w), Inputs(0.0, js(w, 0.0, q), (jc(w, 0.0, q),), g,
                                                 np.eye(4)))
    assert only(v) == ("estop", Reason.WORLD_VOXEL) and v.estop.links == ("panda_link7",)
    none = replace(w, capsules=CapsuleSet([], w.tree), edges=w.tree.edges_to(()),
                   pair_i=np.zeros(0, np.intp), pair_j=np.zeros(0, np.intp),
                   hand=np.zeros(0, bool))
    v = decide(none, Memory.initial(w), Inputs(0.0, js(w, 0.0, q), (jc(w, 0.0, q),), g,
                                               np.eye(4)))
    assert v.forward is not None and v.findings == ()


def test_an_envelope_only_model_forwards_within_the_envelope() -> None:
    m = model()
    env = replace(m, checks=frozenset({"envelope"}))
    fold = home(m, panda_joint4=-3.0, panda_joint6=0.5)
    c = JointCommand(0.0, ("panda_joint6",), np.array([0.51]), "t")
    v = decide(env, Memory.initial(m), Inputs(0.0, js(m, 0.0, fold), (c,)))
    assert v.forward is not None and v.findings == ()
    np.testing.assert_array_equal(v.memory.ref[col(m, "panda_joint6")], 0.51)
