"""HZ-012, the grasp exclusion: decided only in decide_posture, compiled into the plan,
never without the world voxel check, and in the kernel exactly "the declared, verified
object's cells (+1 voxel), for the hand links only"."""

from __future__ import annotations

import functools
import itertools
from pathlib import Path

import numpy as np
import pytest
from tf_script import BusTf

from openral_cfg.compiler.plan import RuntimePlan, seal
from openral_cfg.compiler.verify import verify_plan
from openral_cfg.components.safety_kernel import SafetyKernel
from openral_cfg.compose import compile_robot
from openral_cfg.contracts.messages import (
    DetectedObject,
    GraspDeclaration,
    JointCommand,
    JointState,
    KernelStatus,
    TransformStamped,
    VoxelGrid,
    WorldObjects,
)
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.description.models import SafetySpec
from openral_cfg.geometry import make_transform, rpy_to_matrix
from openral_cfg.kinds.task_controller import TaskControllerParams
from openral_cfg.model.collision import exclude_object_cells
from openral_cfg.runtime.bus import Bus
from openral_cfg.runtime.component import RuntimeContext
from openral_cfg.safety.decide import GraspReason, Inputs, KernelModel, Memory, Reason, decide
from openral_cfg.safety.params import SafetyKernelParams
from openral_cfg.safety.posture import baseline_violations, decide_posture, hand_links, is_baseline
from openral_cfg.safety.verification import PlanVerification
from openral_cfg.trust import find_basis, verify_for_run

ROBOTS = Path(__file__).resolve().parents[2] / "robots"
HAND = ("panda_hand", "panda_leftfinger", "panda_link7", "panda_link8", "panda_rightfinger")
HOME = {"panda_joint2": -0.785, "panda_joint4": -2.356, "panda_joint6": 1.571,
        "panda_joint7": 0.785, "panda_finger_joint1": 0.04, "panda_finger_joint2": 0.04}
RES = 0.05
ORIGIN = np.array([-0.4, -1.0, -0.1])
SHAPE = (40, 40, 48)
SAFETY = SafetySpec(max_joint_speed_factor=0.5, world_voxel_margin_m=0.02,
                    world_voxel_deadline_s=1.0)


@functools.cache
def _grab_plan(check: bool, **kw: object) -> RuntimePlan:
    opts = LaunchOptions(enable_octomap=True, enable_octomap_kernel_check=check,
                         enable_object_detector=True, grab="mug", **kw)  # type: ignore[arg-type]
    compiled = compile_robot("panda_mobile", ROBOTS, opts)
    assert compiled.plan is not None, compiled.diagnostics
    return compiled.plan


# -- the pure function -----------------------------------------------------------------------

def test_exclusion_clears_exactly_the_padded_box_and_copies() -> None:
    occ = np.ones((20, 20, 20), np.uint8)
    origin = np.zeros(3)
    # Grid rotated 90 deg about z and shifted in the map: the box is tested in the map.
    map_from_grid = make_transform(rpy_to_matrix((0.0, 0.0, np.pi / 2)), (1.0, 0.0, 0.0))
    centre, extent = np.array([0.5, 0.4, 0.3]), np.array([0.1, 0.2, 0.1])
    out = exclude_object_cells(occ, origin, RES, map_from_grid, centre, extent)
    assert occ.all()  # the input is untouched
    idx = np.argwhere(np.ones_like(occ))
    cm = (origin + (idx + 0.5) * RES) @ map_from_grid[:3, :3].T + map_from_grid[:3, 3]
    inside = np.all(np.abs(cm - centre) <= extent / 2 + RES, axis=1)
    assert inside.sum() == (4 * 6 * 4)  # (0.1+0.1)/0.05 x (0.2+0.1)/0.05 x ... cell centres
    cleared = out[idx[:, 0], idx[:, 1], idx[:, 2]] == 0
    assert np.array_equal(cleared, inside)


def test_exclusion_of_a_non_finite_box_clears_nothing() -> None:
    occ = np.ones((4, 4, 4), np.uint8)
    out = exclude_object_cells(occ, np.zeros(3), RES, np.eye(4), np.array([np.nan, 0, 0]),
                               np.ones(3))
    assert out.all()


# -- the posture -------------------------------------------------------------------------------

@pytest.mark.parametrize(("octomap", "check", "capsules", "grab"),
                         list(itertools.product([False, True], repeat=4)))
def test_exclusion_only_on_top_of_the_voxel_check(octomap: bool, check: bool, capsules: bool,
                                                  grab: bool) -> None:
    p = decide_posture(octomap, check, capsules, SAFETY, grasp_requested=grab,
                       grasp_links=HAND)
    assert p.grasp_exclusion == (p.world_voxel_enabled and grab)
    assert bool(p.grasp_links) == p.grasp_exclusion
    assert baseline_violations(p, SAFETY) == []
    if not p.world_voxel_enabled:
        assert is_baseline(p)  # the baseline never carries an exclusion


def test_an_exclusion_without_the_voxel_check_is_below_baseline() -> None:
    base = decide_posture(False, True, True, SAFETY)
    forged = base.model_copy(update={"grasp_exclusion": True, "grasp_links": HAND})
    assert not is_baseline(forged)
    assert any("grasp exclusion without the world_voxel" in p
               for p in baseline_violations(forged, SAFETY))


def test_hand_links_are_the_gripper_rigid_body() -> None:
    plan = _grab_plan(True)
    kernel = plan.component("safety_kernel").typed(SafetyKernelParams)  # type: ignore[union-attr]
    assert hand_links(kernel.joints) == HAND
    assert "panda_link6" not in HAND and "panda_link5" not in HAND


# -- compiled into the plan ------------------------------------------------------------------

def test_baseline_posture_plan_has_no_exclusion_and_no_grasp_wiring() -> None:
    plan = _grab_plan(False)  # --no-enable-octomap-kernel-check: the baseline
    assert is_baseline(plan.kernel)
    assert plan.kernel.grasp_exclusion is False and plan.kernel.grasp_links == ()
    kernel = plan.component("safety_kernel")
    ctl = plan.component("task_controller")
    assert kernel is not None and ctl is not None
    assert "/openral/task/grasp" not in kernel.subscribes + ctl.publishes
    assert ctl.typed(TaskControllerParams).grab is not None  # the task still runs


def test_check_on_plan_has_the_exclusion_wired() -> None:
    plan = _grab_plan(True)
    assert plan.kernel.grasp_exclusion and plan.kernel.grasp_links == HAND
    kernel, ctl = plan.component("safety_kernel"), plan.component("task_controller")
    assert kernel is not None and ctl is not None
    assert "/openral/task/grasp" in kernel.subscribes and "/openral/task/grasp" in ctl.publishes


def test_a_plan_edited_to_add_the_exclusion_is_refused() -> None:
    plan = _grab_plan(False)
    forged_posture = plan.kernel.model_copy(update={"grasp_exclusion": True,
                                                    "grasp_links": HAND})
    comps = []
    for c in plan.components:
        if c.kind == "safety_kernel":
            c = c.model_copy(update={"params": {**c.params,
                                                "posture": forged_posture.model_dump()}})
        comps.append(c)
    forged = seal(plan.model_copy(update={"kernel": forged_posture,
                                          "components": tuple(comps)}))
    basis = find_basis(forged, ROBOTS, None, "<plan>")
    assert not isinstance(basis, list), basis
    codes = {d.code for d in verify_plan(forged, basis)}
    assert codes == {"OR502"}


def test_grab_without_perception_is_OR450() -> None:
    compiled = compile_robot("panda_mobile", ROBOTS, LaunchOptions(grab="mug"))
    assert compiled.plan is None
    assert "OR450" in {d.code for d in compiled.diagnostics}


def test_grab_on_a_fixed_arm_is_OR451() -> None:
    """franka_panda has an arm and a gripper but no base the task could drive."""
    opts = LaunchOptions(enable_octomap=True, enable_object_detector=True, grab="mug")
    compiled = compile_robot("franka_panda", ROBOTS, opts)
    assert compiled.plan is None
    found = [d for d in compiled.diagnostics if d.code == "OR451"]
    assert len(found) == 1 and "0 base joint(s)" in found[0].message


def test_unknown_start_pose_is_OR452() -> None:
    compiled = compile_robot("panda_mobile", ROBOTS, LaunchOptions(start="sofa"))
    assert compiled.plan is None
    found = [d for d in compiled.diagnostics if d.code == "OR452"]
    assert found and "clear" in found[0].hint


# -- in the kernel -----------------------------------------------------------------------------

class GraspRig:
    """A check-on, exclusion-on kernel shell on its own bus, fed by hand through its
    ports (so the shell's wiring of the grasp inputs is under test too); the base stays
    at the map origin."""

    def __init__(self) -> None:
        plan = _grab_plan(True)
        node = plan.component("safety_kernel")
        assert node is not None
        self.bus = Bus()
        self.tf = BusTf(self.bus)  # the kernel reads TF from /tf and /tf_static only
        self.tf.set_transform(TransformStamped(0.0, "map", "base_link", np.eye(4)), static=True)
        token = verify_for_run(plan, ROBOTS)
        assert isinstance(token, PlanVerification), token
        ctx = RuntimeContext(bus=self.bus, seed=0, robots_dir=ROBOTS, scenes_dir=ROBOTS,
                             plan_hash=plan.plan_hash, verification=token)
        self.kernel = SafetyKernel(node, ctx)
        self.p: SafetyKernelParams = self.kernel.params
        self.names = self.kernel.tree.movable_names
        self.out = self.bus.subscribe(self.p.command_out_topic, "test")
        self.status = self.bus.subscribe(self.p.status_topic, "test")
        self.kernel.start()
        self.status.drain()

    def q(self, **overrides: float) -> np.ndarray:
        values = {**HOME, **overrides}
        return np.array([values.get(n, 0.0) for n in self.names])

    def capsule_end(self, q: np.ndarray, link: str, beyond_m: float = 0.0) -> np.ndarray:
        """The capsule's end point, or a point ``beyond_m`` further along its axis."""
        return capsule_end(self.kernel.model, q, link, beyond_m)

    def feed(self, t: float, q: np.ndarray, occ: np.ndarray, obj: DetectedObject | None,
             declare: GraspDeclaration | None) -> None:
        self.bus.publish(self.p.joint_states_topic, JointState(t, self.names, q, 0 * q))
        self.bus.publish("/openral/world_voxels", _grid(t, occ))
        assert self.p.objects_topic is not None and self.p.grasp_topic is not None
        self.bus.publish(self.p.objects_topic, WorldObjects(t, (obj,) if obj else ()))
        if declare is not None:
            self.bus.publish(self.p.grasp_topic, declare)

    def tick(self, t: float, q: np.ndarray) -> tuple[list[JointCommand], list[KernelStatus]]:
        self.bus.publish(self.p.command_in_topic, JointCommand(t, self.names, q, "test"))
        self.kernel.step(t)
        return self.out.drain(), self.status.drain()


def capsule_end(m: KernelModel, q: np.ndarray, link: str, beyond_m: float = 0.0) -> np.ndarray:
    start, end = m.capsules.segments(m.tree.link_poses(q))
    i = m.capsules.links.index(link)
    axis = (end[0, i] - start[0, i]) / np.linalg.norm(end[0, i] - start[0, i])
    return end[0, i] + beyond_m * axis


def _grid(t: float, occ: np.ndarray) -> VoxelGrid:
    return VoxelGrid(stamp=t, frame_id="base_link", origin=ORIGIN, resolution=RES, size=SHAPE,
                     occupancy=occ)


def _cell(p: np.ndarray) -> tuple[int, int, int]:
    i, j, k = (int(c) for c in np.floor((p - ORIGIN) / RES))
    return i, j, k


def _mug_at(p: np.ndarray, label: str = "mug", seen: float = 0.0) -> DetectedObject:
    return DetectedObject(track_id=7, label=label, xyz=tuple(p), extent=(0.05, 0.05, 0.05),
                          confidence=0.9, frame_id="map", observations=10, last_seen=seen)


DECL = GraspDeclaration(stamp=0.0, track_id=7, label="mug", active=True, source="test")


@pytest.fixture()
def rig() -> GraspRig:
    return GraspRig()


def _object_grid(rig: GraspRig | KernelModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # The object's voxel between the fingers: past link7's capsule (the hand's), within
    # its reach + margin, and out of reach of every other link.
    m = rig.kernel.model if isinstance(rig, GraspRig) else rig
    tip = capsule_end(m, q, "panda_link7", beyond_m=0.07)
    occ = np.zeros(SHAPE, np.uint8)
    occ[_cell(tip)] = 1
    return occ, tip


def test_declared_verified_object_lets_the_hand_close_in(rig: GraspRig) -> None:
    q = rig.q()
    occ, tip = _object_grid(rig, q)
    rig.feed(0.0, q, occ, _mug_at(tip), DECL)
    out, status = rig.tick(0.0, q)
    assert len(out) == 1 and not [s for s in status if s.state == "estop"]
    assert rig.kernel.grasp_verified_ticks >= 1


@pytest.mark.parametrize("why", ["undeclared", "wrong_label", "stale_track", "no_track"])
def test_without_a_verified_declaration_the_hand_is_stopped(rig: GraspRig, why: str) -> None:
    q = rig.q()
    occ, tip = _object_grid(rig, q)
    obj = {"undeclared": _mug_at(tip), "wrong_label": _mug_at(tip, label="bowl"),
           "stale_track": _mug_at(tip, seen=-3.0), "no_track": None}[why]
    rig.feed(0.0, q, occ, obj, None if why == "undeclared" else DECL)
    _out, status = rig.tick(0.0, q)
    assert status[-1].state == "estop" and status[-1].kind == "world"
    assert status[-1].links == ("panda_link7",)


def test_forearm_into_the_counter_during_a_grasp_is_stopped(rig: GraspRig) -> None:
    """The grasp is declared and verified (the hand may touch the mug's cells), and the
    command drives the forearm (panda_link5) into a counter cell: E-stop on link5."""
    q = rig.q()
    occ, tip = _object_grid(rig, q)
    rig.feed(0.0, q, occ, _mug_at(tip), DECL)
    out, status = rig.tick(0.0, q)
    assert len(out) == 1 and not [s for s in status if s.state == "estop"]
    # One small step of joint 2 (within the speed bound) brings the forearm's capsule end
    # onto a counter cell placed there; the cell is far outside the mug's padded box.
    q2 = q.copy()
    q2[rig.names.index("panda_joint2")] += 0.01
    elbow = (rig.capsule_end(q2, "panda_link5") + rig.capsule_end(q2, "panda_link5", -0.25)) / 2
    assert np.any(np.abs(elbow - tip) > 0.025 + RES + RES)
    counter = occ.copy()
    counter[_cell(elbow)] = 1
    rig.feed(0.02, q, counter, _mug_at(tip, seen=0.02), None)
    out, status = rig.tick(0.02, q2)
    assert out == []
    assert status[-1].state == "estop" and status[-1].kind == "world"
    assert status[-1].links == ("panda_link5",)
    assert rig.kernel.grasp_verified_ticks >= 1  # the exclusion was active all along


def test_the_shell_publishes_what_became_of_a_declaration(rig: GraspRig) -> None:
    q = rig.q()
    occ, tip = _object_grid(rig, q)
    rig.feed(0.0, q, occ, _mug_at(tip), DECL)
    _out, status = rig.tick(0.0, q)
    granted = [s for s in status if s.reason == GraspReason.ACCEPTED.value]
    assert len(granted) == 1 and granted[0].state == "ok"


# -- the pure core (kernel_core.decide) ---------------------------------------------------------

IDENTITY = np.eye(4)


@functools.cache
def _model(check: bool) -> KernelModel:
    node = _grab_plan(check).component("safety_kernel")
    assert node is not None
    return KernelModel.from_params(node.typed(SafetyKernelParams))


def _home(m: KernelModel) -> np.ndarray:
    return np.array([HOME.get(n, 0.0) for n in m.tree.movable_names])


def _inputs(m: KernelModel, t: float, q: np.ndarray, occ: np.ndarray,
            obj: DetectedObject | None, *decls: GraspDeclaration,
            map_from_grid: np.ndarray | None = IDENTITY) -> Inputs:
    names = m.tree.movable_names
    return Inputs(now=t, state=JointState(t, names, q, 0 * q),
                  commands=(JointCommand(t, names, q, "test"),), grid=_grid(t, occ),
                  grid_from_base=np.eye(4), declarations=decls,
                  tracks=WorldObjects(t, (obj,) if obj else ()), map_from_grid=map_from_grid)


def test_model_has_the_exclusion_only_with_the_voxel_check() -> None:
    on, off = _model(True), _model(False)
    assert on.world and on.grasp
    assert tuple(sorted(np.asarray(on.capsules.links)[on.hand])) == tuple(
        sorted(set(HAND) & set(on.capsules.links)))
    assert not off.world and not off.grasp and not off.hand.any()


@pytest.mark.parametrize(("why", "reason"), [
    ("wrong_label", GraspReason.LABEL_MISMATCH), ("stale_track", GraspReason.TRACK_STALE),
    ("no_track", GraspReason.NO_TRACK), ("bad_box", GraspReason.TRACK_INVALID)])
def test_core_refuses_an_unverifiable_declaration_with_its_reason(why: str,
                                                                  reason: GraspReason) -> None:
    m = _model(True)
    q = _home(m)
    occ, tip = _object_grid(m, q)
    obj = {"wrong_label": _mug_at(tip, label="bowl"), "stale_track": _mug_at(tip, seen=-3.0),
           "no_track": None,
           "bad_box": DetectedObject(track_id=7, label="mug", xyz=(np.nan, 0.0, 0.0),
                                     extent=(0.05, 0.05, 0.05), confidence=0.9,
                                     frame_id="map", observations=3, last_seen=0.0)}[why]
    v = decide(m, Memory.initial(m), _inputs(m, 0.0, q, occ, obj, DECL))
    assert [e.reason for e in v.grasp_events] == [reason]
    assert v.memory.grasp is None and v.exclusion_checks == 0
    assert v.forward is None and v.estop is not None
    assert (v.estop.reason, v.estop.links) == (Reason.WORLD_VOXEL, ("panda_link7",))


def test_core_grant_lives_in_memory_is_pure_and_ends() -> None:
    m = _model(True)
    q = _home(m)
    occ, tip = _object_grid(m, q)
    mem0 = Memory.initial(m)
    v = decide(m, mem0, _inputs(m, 0.0, q, occ, _mug_at(tip), DECL))
    assert [e.reason for e in v.grasp_events] == [GraspReason.ACCEPTED]
    assert v.forward is not None and v.estop is None and v.exclusion_checks >= 1
    assert mem0.grasp is None  # decide mutates nothing
    g = v.memory.grasp
    assert g is not None and g.track_id == 7
    assert np.allclose(g.hi - g.lo, 0.05)
    # The grant carries over: a later tick, the track no longer seen (the hand hides it).
    v2 = decide(m, v.memory, _inputs(m, 1.0, q, occ, None))
    assert v2.forward is not None and v2.estop is None and not v2.grasp_events
    # Withdrawn: the same command is an E-stop on the hand again.
    withdraw = GraspDeclaration(1.02, 7, "mug", active=False, source="test")
    v3 = decide(m, v2.memory, _inputs(m, 1.02, q, occ, None, withdraw))
    assert [e.reason for e in v3.grasp_events] == [GraspReason.WITHDRAWN]
    assert v3.memory.grasp is None and v3.estop is not None
    # Expired: grasp_max_duration_s after the grant, nothing is excluded any more.
    late = m.params.grasp_max_duration_s + 0.02
    v4 = decide(m, v2.memory, _inputs(m, late, q, occ, None))
    assert [e.reason for e in v4.grasp_events] == [GraspReason.EXPIRED]
    assert v4.memory.grasp is None and v4.estop is not None
    # A reset clears the grant with the latch.
    assert v.memory.reset().grasp is None


def test_core_without_a_grid_placement_excludes_nothing() -> None:
    """A grant whose box cannot be placed in the grid (no TF map -> grid) is not used."""
    m = _model(True)
    q = _home(m)
    occ, tip = _object_grid(m, q)
    v = decide(m, Memory.initial(m), _inputs(m, 0.0, q, occ, _mug_at(tip), DECL,
                                             map_from_grid=None))
    assert v.memory.grasp is not None and v.exclusion_checks == 0
    assert v.estop is not None and v.estop.links == ("panda_link7",)


def test_core_lets_the_fingers_into_the_objects_cells_and_nothing_else() -> None:
    """Fingers open (5 cm each) round a declared, verified object: the object's own cell
    between the fingertips is left to the hand, but a cell 3 cm out and 4 cm below the
    left finger's capsule, outside the object's box + 1 voxel, still stops that finger."""
    m = _model(True)
    names = m.tree.movable_names
    q = np.array([{**HOME, "panda_finger_joint1": 0.05, "panda_finger_joint2": 0.05}.get(n, 0.0)
                  for n in names])
    poses = m.tree.link_poses(q)
    hand = poses[0, m.tree.link_index["panda_hand"]]
    _start, end = m.capsules.segments(poses)
    tips = [end[0, m.capsules.links.index(f)] for f in ("panda_leftfinger", "panda_rightfinger")]
    centre = (tips[0] + tips[1]) / 2
    beside = tips[0] + 0.03 * hand[:3, 1] + 0.04 * hand[:3, 2]
    side_idx = (10, 10, 10)
    origin = beside - (np.array(side_idx) + 0.5) * RES  # the cell beside is centred there
    obj_idx = tuple(int(c) for c in np.floor((centre - origin) / RES))
    obj = DetectedObject(track_id=7, label="mug", xyz=tuple(centre), extent=(0.05, 0.05, 0.05),
                         confidence=0.9, frame_id="map", observations=10, last_seen=0.0)

    def run(*cells: tuple[int, int, int]):
        occ = np.zeros(SHAPE, np.uint8)
        for c in cells:
            occ[c] = 1
        grid = VoxelGrid(stamp=0.0, frame_id="base_link", origin=origin, resolution=RES,
                         size=SHAPE, occupancy=occ)
        return occ, decide(m, Memory.initial(m), Inputs(
            now=0.0, state=JointState(0.0, names, q, 0 * q),
            commands=(JointCommand(0.0, names, q, "test"),), grid=grid,
            grid_from_base=np.eye(4), declarations=(DECL,),
            tracks=WorldObjects(0.0, (obj,)), map_from_grid=IDENTITY))

    occ, v = run(obj_idx, side_idx)
    # The exclusion clears the object's cell and keeps the one beside the finger.
    kept = exclude_object_cells(occ, origin, RES, IDENTITY, centre, np.full(3, 0.05))
    assert not kept[obj_idx] and kept[side_idx]
    assert v.memory.grasp is not None and v.exclusion_checks >= 1
    assert v.estop is not None and v.estop.reason == Reason.WORLD_VOXEL
    assert v.estop.links == ("panda_leftfinger",) and v.estop.cell == side_idx
    _occ, v = run(obj_idx)
    assert v.estop is None and v.forward is not None  # the object's own cell: the hand's


def test_core_ignores_grasp_inputs_without_the_exclusion() -> None:
    """The baseline kernel (--no-enable-octomap-kernel-check) has no world check to narrow:
    declarations change nothing and leave no trace."""
    m = _model(False)
    q = _home(m)
    occ, tip = _object_grid(_model(True), q)
    v = decide(m, Memory.initial(m), _inputs(m, 0.0, q, occ, _mug_at(tip), DECL))
    assert v.grasp_events == () and v.memory.grasp is None and v.exclusion_checks == 0
    assert v.forward is not None  # the baseline does not check voxels at all


@pytest.mark.parametrize(("octomap", "check", "detector"),
                         list(itertools.product([False, True], repeat=3)))
def test_every_grab_plan_keeps_the_invariant(octomap: bool, check: bool, detector: bool) -> None:
    """Over every flag combination with --grab: the plan is refused (OR450) without the
    map and the detector; otherwise the exclusion exists iff world_voxel does, the grasp
    topic is wired iff the exclusion exists, and with the check off the posture is exactly
    the --no-enable-octomap baseline."""
    opts = LaunchOptions(enable_octomap=octomap, enable_octomap_kernel_check=check,
                         enable_object_detector=detector, grab="mug")
    compiled = compile_robot("panda_mobile", ROBOTS, opts)
    if not (octomap and detector):
        assert compiled.plan is None
        assert "OR450" in {d.code for d in compiled.diagnostics}
        return
    plan = compiled.plan
    assert plan is not None
    k = plan.kernel
    assert k.grasp_exclusion == k.world_voxel_enabled == check
    kernel, ctl = plan.component("safety_kernel"), plan.component("task_controller")
    assert kernel is not None and ctl is not None
    assert ("/openral/task/grasp" in kernel.subscribes) == k.grasp_exclusion
    assert ("/openral/task/grasp" in ctl.publishes) == k.grasp_exclusion
    assert baseline_violations(k, SafetySpec()) == []
    if not check:
        baseline = compile_robot("panda_mobile", ROBOTS, LaunchOptions()).plan
        assert baseline is not None and k == baseline.kernel
