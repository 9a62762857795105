"""Seeded object placements for `openral bench grab --placements N` (issue 17).

An object is placed at N random poses drawn over the scene's support surfaces, and a
pose is kept only if the grab could in principle be done there. Everything is read from
the scene's MJCF (its geoms at qpos0, MuJoCo's sizes) and from the compiled plan (the
task's own footprint, standoffs, grasp choice and IK); nothing is tuned to the kitchen.

**Support surfaces.** A static box geom (on the worldbody) named ``…_top`` or
``…_top<N>`` whose z axis is vertical; its top face (centre z + half height) is the
surface, its x/y half sizes and heading the face. In the kitchen: counter_back_top,
counter_back_top2, counter_side_top, island_top (the 10 and 15 cm strips beside the
sink, counter_sink_front/back, are not named tops and are not used).

**Draws.** ``numpy.random.default_rng(seed)``: a surface with probability proportional to
its face's area, then x, y uniform on the face and yaw uniform in [-pi, pi); drawn until
N are kept or ``max_draws`` are spent. The object's body is set at that x, y and yaw
(about z), ``REST_GAP_M`` above the face (the kitchen's objects rest 0.5 mm above it).

**Kept iff all of:**
1. *on the face*: the object's footprint (below) lies inside the face's rectangle;
2. *clear of the fixtures*: the footprint grown by ``MARGIN_M`` on every side overlaps
   the floor-plane footprint of no static geom (every geom of the worldbody but planes,
   colliding or only seen: the camera sees both) whose height range meets the object's
   own above the face, (top, top + object height]: the stove, the kettle, the toaster,
   the island's board, a wall, the backsplash;
3. *clear of the other objects*: that grown footprint overlaps no other scene object's
   footprint at its home pose (the other objects stay where they are); and *clear of
   the robot where it starts*: the object's box (its geoms' box in its body frame, at
   the pose) keeps ``MARGIN_M`` from every capsule of the task's collision model with
   the arm at home and the base at the start (a bottle drawn under the arm's home pose
   was knocked off the counter at t = 0);
4. *within the arm's reach from a free base pose*, by the task's own numbers
   (``ReachModel.from_plan``): some base pose of the task's standoff candidates
   (``task/grasp.standoff_candidates``: the task's standoff distances, 16 headings facing
   the object, cheapest from the start first) is free, lies on a base path from the
   start, and from it the task's IK (``task/ik.solve_ik`` on the plan's ArmModel) puts
   the pad centre on a grasp the task would try (``task/grasp.grasp_options`` for the
   object's box as the voxels give it, its upright and tilted top-down and side grasps)
   and on its pre-grasp and lift points, each within the reach bound of the shoulder
   (``ArmModel.reach_m``, the task's first test) before any IK. *Free* and *a path*
   are the task's own tests (``task/navigation``): the footprint grown by the margin and
   the sweep at the map's resolution covers no occupied cell centre of a floor map made
   from the scene, and ``plan_base_path`` (turn in place, A*) finds a path on it. The
   floor map marks every cell of the voxel resolution whose square overlaps the
   footprint of a static geom whose height range, grown by half a cell, meets the task's
   obstacle band (or touches it: a face on a cell's side fills that cell too, as
   OctoMap does): the cells OctoMap would fill if it had seen everything.

It is a necessary condition, not a plan: the arm's clearance to the voxels, the lines
between the poses and what the camera sees from the start are the task's to find.

Footprints are rectangles: an object's is the axis-aligned box of its geoms in its own
body frame (exact per primitive: box, sphere, capsule, cylinder), turned by the yaw; a
fixture's is the box's own rectangle when its z axis is vertical, else its world-axis
box (a cylinder's square encloses its circle), so a pose clear of it is clear of the
geom. Overlap is the separating-axis test of two convex polygons; touching counts.
"""

from __future__ import annotations

import dataclasses
import math
import re
import shutil
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from openral_cfg.description.mjcf_geometry import BodyPose, GeomFact
from openral_cfg.model.capsule_distance import capsule_clearances
from openral_cfg.task.grasp import (
    GraspChoice,
    GraspRefusal,
    GripperModel,
    grasp_options,
    standoff_candidates,
)
from openral_cfg.task.ik import ArmModel, look_rotation, solve_ik
from openral_cfg.task.navigation import (
    Footprint,
    ObstacleMap,
    escape_pose,
    for_planning,
    plan_base_path,
)

if TYPE_CHECKING:
    from openral_cfg.compiler.plan import RuntimePlan

MARGIN_M = 0.02  # an object's footprint is grown by this against fixtures and objects
REST_GAP_M = 0.0005  # a placed object's lowest point over the face (as kitchen.xml)
SUPPORT_NAME = re.compile(r"(^|_)top\d*$")
REJECTIONS = ("off_support", "fixture", "object", "robot", "out_of_reach")


# -- planar geometry ------------------------------------------------------------------------
@dataclass(frozen=True)
class Rect:
    """A rectangle in the floor plane: centre, half sizes along its own axes, heading."""

    centre: tuple[float, float]
    half: tuple[float, float]
    yaw: float = 0.0

    def corners(self) -> np.ndarray:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        hx, hy = self.half
        local = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
        return local @ np.array([[c, s], [-s, c]]) + np.asarray(self.centre)

    def grown(self, by: float) -> Rect:
        return Rect(self.centre, (self.half[0] + by, self.half[1] + by), self.yaw)

    def contains(self, points: np.ndarray, tol: float = 1e-9) -> bool:
        """Every (k, 2) point inside (or on) the rectangle."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        rel = np.atleast_2d(points) - np.asarray(self.centre)
        u = rel @ np.array([c, s])
        v = rel @ np.array([-s, c])
        return bool((np.abs(u) <= self.half[0] + tol).all()
                    and (np.abs(v) <= self.half[1] + tol).all())

    @property
    def area(self) -> float:
        return 4.0 * self.half[0] * self.half[1]


def overlap(a: np.ndarray, b: np.ndarray, touching: bool = True) -> bool:
    """Whether two convex polygons ((k, 2) corners in order) overlap: no edge normal of
    either separates them (the separating-axis theorem). Touching counts, unless not
    ``touching`` (then only overlapping interiors do, to 1e-9 m)."""
    gap = 0.0 if touching else 1e-9
    for poly in (a, b):
        edges = np.roll(poly, -1, axis=0) - poly
        for e in edges:
            n = np.array([-e[1], e[0]]) / (float(np.hypot(e[0], e[1])) or 1.0)
            pa, pb = a @ n, b @ n
            if pa.max() < pb.min() + gap or pb.max() < pa.min() + gap:
                return False
    return True


def _half_extents(g: GeomFact, frame_from_world: np.ndarray) -> np.ndarray:
    """The geom's exact axis-aligned half extents in a frame (rotation frame_from_world)."""
    r = frame_from_world @ np.array(g.mat).reshape(3, 3)
    size = np.array(g.size)
    if g.kind == "box":
        return np.abs(r) @ size
    if g.kind == "sphere":
        return np.full(3, size[0])
    a = np.abs(r[:, 2])  # the axis, in the frame
    if g.kind == "capsule":
        return size[0] + size[1] * a
    if g.kind == "cylinder":
        return size[0] * np.sqrt(np.clip(1.0 - a ** 2, 0.0, 1.0)) + size[1] * a
    raise ValueError(f"no extent for a {g.kind}")


# -- the scene --------------------------------------------------------------------------------
@dataclass(frozen=True)
class Support:
    name: str
    face: Rect
    top_z: float


@dataclass(frozen=True)
class Solid:
    """A static geom as the sampler sees it: its floor footprint and height range."""

    name: str
    footprint: Rect
    z: tuple[float, float]


@dataclass(frozen=True)
class ObjectShape:
    """A scene object: its geoms' box in its body frame and its home pose."""

    label: str
    body: str
    lo: tuple[float, float, float]  # body frame
    hi: tuple[float, float, float]
    home: tuple[float, float, float, float]  # x, y, z, yaw of the body

    @property
    def height(self) -> float:
        return self.hi[2] - self.lo[2]

    def footprint(self, x: float, y: float, yaw: float) -> Rect:
        mid = (np.array(self.lo[:2]) + np.array(self.hi[:2])) / 2
        c, s = math.cos(yaw), math.sin(yaw)
        centre = np.array([x, y]) + np.array([[c, -s], [s, c]]) @ mid
        return Rect((float(centre[0]), float(centre[1])),
                    ((self.hi[0] - self.lo[0]) / 2, (self.hi[1] - self.lo[1]) / 2), yaw)

    def body_z(self, top_z: float) -> float:
        """The body's z that puts the object's lowest point REST_GAP_M over ``top_z``."""
        return top_z + REST_GAP_M - self.lo[2]


@dataclass(frozen=True)
class SceneLayout:
    supports: tuple[Support, ...]
    fixtures: tuple[Solid, ...]
    objects: dict[str, ObjectShape]

    def support(self, name: str) -> Support:
        return next(s for s in self.supports if s.name == name)


def _solid(g: GeomFact) -> Solid:
    half = _half_extents(g, np.eye(3))
    mat = np.array(g.mat).reshape(3, 3)
    z = (g.pos[2] - half[2], g.pos[2] + half[2])
    if g.kind == "box" and abs(mat[2, 2]) > 1 - 1e-9:  # vertical: its own rectangle
        return Solid(g.shown, Rect((g.pos[0], g.pos[1]), (g.size[0], g.size[1]),
                                   math.atan2(mat[1, 0], mat[0, 0])), z)
    return Solid(g.shown, Rect((g.pos[0], g.pos[1]), (float(half[0]), float(half[1]))), z)


def layout_of(geoms: tuple[GeomFact, ...], bodies: dict[str, BodyPose],
              objects: dict[str, str]) -> SceneLayout:
    """The supports, the fixtures and the objects (label -> body) of a scene's geoms."""
    supports, fixtures = [], []
    for g in geoms:
        if g.body != "world" or g.kind == "plane":
            continue
        mat = np.array(g.mat).reshape(3, 3)
        if g.kind == "box" and SUPPORT_NAME.search(g.name) and abs(mat[2, 2]) > 1 - 1e-9:
            supports.append(Support(g.name, Rect((g.pos[0], g.pos[1]), (g.size[0], g.size[1]),
                                                 math.atan2(mat[1, 0], mat[0, 0])),
                                    g.pos[2] + g.size[2]))
        fixtures.append(_solid(g))
    shapes = {}
    for label, body in objects.items():
        pose = bodies[body]
        rot = np.array(pose.mat).reshape(3, 3)
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        for g in geoms:
            if g.body != body:
                continue
            centre = rot.T @ (np.array(g.pos) - np.array(pose.pos))
            half = _half_extents(g, rot.T)
            lo, hi = np.minimum(lo, centre - half), np.maximum(hi, centre + half)
        if not np.isfinite(lo).all():
            raise ValueError(f"object {label!r}: body {body!r} has no geoms")
        shapes[label] = ObjectShape(label, body, tuple(float(v) for v in lo),  # type: ignore[arg-type]
                                    tuple(float(v) for v in hi),  # type: ignore[arg-type]
                                    (*pose.pos, math.atan2(rot[1, 0], rot[0, 0])))
    if not supports:
        raise ValueError("the scene has no support surface (a box geom named …_top)")
    return SceneLayout(tuple(supports), tuple(fixtures), shapes)


def load_layout(scene_yaml: Path) -> SceneLayout:
    """The layout of a scene file (its MJCF compiled once, cached like every MJCF fact)."""
    from openral_cfg.description.mjcf import compile_mjcf
    from openral_cfg.description.scene import load_scene

    scene = load_scene(scene_yaml)
    compiled = compile_mjcf((scene_yaml.parent / scene.mjcf).read_text(encoding="utf-8"))
    if isinstance(compiled, str):
        raise ValueError(f"{scene_yaml.parent / scene.mjcf}: {compiled}")
    return layout_of(compiled.geoms, compiled.body_poses,
                     {o.label: o.body for o in scene.objects})


def floor_map(fixtures: tuple[Solid, ...], band: tuple[float, float],
              resolution: float) -> ObstacleMap:
    """The task's obstacle map as OctoMap would fill it having seen everything: every cell
    whose square overlaps or touches the footprint of a fixture whose height range, grown
    by half a cell, meets ``band``."""
    tall = [f for f in fixtures if f.z[1] + resolution / 2 >= band[0]
            and f.z[0] - resolution / 2 <= band[1]]
    corners = np.vstack([f.footprint.corners() for f in tall])
    lo = np.floor(corners.min(axis=0) / resolution) * resolution - resolution
    n = np.ceil((corners.max(axis=0) + resolution - lo) / resolution).astype(int) + 1
    occ = np.zeros((int(n[0]), int(n[1])), dtype=bool)
    h = resolution / 2
    square = np.array([[h, h], [-h, h], [-h, -h], [h, -h]])
    for f in tall:
        poly = f.footprint.corners()
        # One cell beyond on each side: those a face on their side touches.
        i0, j0 = np.floor((poly.min(axis=0) - lo) / resolution).astype(int) - 1
        i1, j1 = np.floor((poly.max(axis=0) - lo) / resolution).astype(int) + 1
        for i in range(max(i0, 0), min(i1, n[0] - 1) + 1):
            for j in range(max(j0, 0), min(j1, n[1] - 1) + 1):
                c = lo + (np.array([i, j]) + 0.5) * resolution
                if occ[i, j]:
                    continue
                cell = c + square
                # A face on a cell's side fills it: OctoMap fills the cell [1.35, 1.40) in
                # front of the back counter's face at x = 1.40 (the face's points land on
                # either side of it), and a standoff whose grown footprint reached that
                # cell's centre was kept here and had no base path in the run.
                if overlap(cell, poly):
                    occ[i, j] = True
    pts = lo + (np.argwhere(occ) + 0.5) * resolution
    return ObstacleMap(origin_xy=lo, resolution=resolution, occupied=occ, points=pts)


# -- the robot --------------------------------------------------------------------------------
@dataclass(frozen=True)
class ReachModel:
    """The task's numbers (kinds/task_controller, components/task_controller.grab_config)
    and where the robot starts, in the scene's frame (the sim's map frame)."""

    arm: ArmModel
    gripper: GripperModel
    footprint: Footprint  # as the task plans with it (margin + sweep at ``resolution``)
    resolution: float
    standoff_distances: tuple[float, ...]
    tilts_rad: tuple[float, ...]
    side_pitches_rad: tuple[float, ...]
    pregrasp_m: float
    lift_m: float
    overhead_clearance_m: float
    obstacle_band: tuple[float, float]
    q_home: np.ndarray  # tree.movable_names order
    start: tuple[float, float, float]  # base_link x, y, yaw
    # The task's capsules at home with the base at the start, map frame: the segments'
    # ends (G, 3) each and the radii (G,), as GrabTask._clearance poses them.
    start_capsules: tuple[np.ndarray, np.ndarray, np.ndarray]

    @staticmethod
    def from_plan(plan: RuntimePlan, robots_dir: Path, scenes_dir: Path) -> ReachModel:
        from openral_cfg.components.task_controller import grab_config
        from openral_cfg.description.mjcf import compile_mjcf
        from openral_cfg.description.scene import load_scene, scene_path
        from openral_cfg.kinds.mujoco_sim import MujocoSimParams
        from openral_cfg.kinds.octomap_server import OctomapServerParams
        from openral_cfg.kinds.task_controller import TaskControllerParams

        ctl = plan.component("task_controller")
        sim_node, octo = plan.component("mujoco_sim"), plan.component("octomap_server")
        if ctl is None or sim_node is None or octo is None:
            raise ValueError("the plan has no grab (task_controller, mujoco_sim, octomap)")
        params = ctl.typed(TaskControllerParams)
        if params.grab is None:
            raise ValueError("the plan has no --grab")
        cfg = grab_config(params.grab, params)
        sim = sim_node.typed(MujocoSimParams)
        robot = compile_mjcf((robots_dir / sim.robot_mjcf).read_text(encoding="utf-8"))
        if isinstance(robot, str) or sim.scene is None:
            raise ValueError(f"{sim.robot_mjcf}: {robot}")
        base = robot.body_poses[sim.base_body]
        pose = load_scene(scene_path(scenes_dir, sim.scene)).start_for(
            sim.robot_mjcf.split("/")[0], sim.start)
        yaw0 = math.radians(pose.yaw_deg)
        c, s = math.cos(yaw0), math.sin(yaw0)
        bx, by = base.pos[0], base.pos[1]
        mat = np.array(base.mat).reshape(3, 3)
        start = (pose.xyz[0] + c * bx - s * by, pose.xyz[1] + s * bx + c * by,
                 yaw0 + math.atan2(mat[1, 0], mat[0, 0]))
        res = octo.typed(OctomapServerParams).resolution
        names = cfg.arm.tree.movable_names
        q = np.array([params.home_joint_positions.get(n, 0.0) for n in names])
        a, b = cfg.capsules.segments(cfg.arm.tree.link_poses(q[None]))
        map_from_base = _pose_matrix(start)
        rot, shift = map_from_base[:3, :3], map_from_base[:3, 3]
        return ReachModel(
            arm=cfg.arm, gripper=cfg.gripper, footprint=for_planning(cfg.footprint, res),
            resolution=res, standoff_distances=cfg.standoff_distances,
            tilts_rad=cfg.tilts_rad, side_pitches_rad=cfg.side_pitches_rad,
            pregrasp_m=cfg.pregrasp_m, lift_m=cfg.lift_m,
            overhead_clearance_m=cfg.overhead_clearance_m, obstacle_band=cfg.obstacle_band,
            q_home=q, start=start,
            start_capsules=(a[0] @ rot.T + shift, b[0] @ rot.T + shift,
                            np.asarray(cfg.capsules.radius, dtype=float)))


def within_reach_bound(arm: ArmModel, base: tuple[float, float, float],
                       grasp: GraspChoice) -> bool:
    """The task's first reach test (GrabTask._within_reach): the pre-grasp, grasp and
    lift points within ``arm.reach_m`` of the shoulder with the base at ``base``."""
    inv = np.linalg.inv(_pose_matrix(base))
    return all(float(np.linalg.norm(inv[:3, :3] @ p + inv[:3, 3] - arm.shoulder)) <= arm.reach_m
               for p in (grasp.pregrasp, grasp.tcp, grasp.lift))


def ik_reaches(arm: ArmModel, q_home: np.ndarray, base: tuple[float, float, float],
               grasp: GraspChoice) -> bool:
    """The task's IK (as GrabTask._arm_plan_rolled seeds it) solves the pre-grasp from
    home, then the grasp and the lift from there, with the base at ``base``."""
    inv = np.linalg.inv(_pose_matrix(base))
    rot = inv[:3, :3] @ look_rotation(grasp.approach, grasp.closing)

    def target(p: np.ndarray) -> np.ndarray:
        t = np.eye(4)
        t[:3, :3] = rot
        t[:3, 3] = inv[:3, :3] @ p + inv[:3, 3]
        return t

    pre = solve_ik(arm, target(grasp.pregrasp), q_home, extra_seeds=3)
    if not pre.ok:
        return False
    q = pre.q
    for p in (grasp.tcp, grasp.lift):
        r = solve_ik(arm, target(p), q, extra_seeds=0, max_iter=300)
        if not r.ok:
            return False
        q = r.q
    return True


def _wrap(yaw: float) -> float:
    """The same heading in (-pi, pi]. plan_base_path's last move is refused when the goal's
    yaw differs from the turn's end by 2 pi (a start and goal a cell apart, the standoff's
    yaw in [pi, 2 pi)): the candidates' headings are given to it wrapped."""
    return math.atan2(math.sin(yaw), math.cos(yaw))


def _pose_matrix(pose: tuple[float, float, float]) -> np.ndarray:
    c, s = math.cos(pose[2]), math.sin(pose[2])
    t = np.eye(4)
    t[:2, :2] = [[c, -s], [s, c]]
    t[:2, 3] = pose[:2]
    return t


# -- one pose ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Placement:
    label: str
    support: str
    x: float
    y: float
    z: float  # the body's
    yaw: float
    base: tuple[float, float, float]  # the base pose that reaches it (x, y, yaw)

    def shown(self) -> str:
        return (f"{self.support} ({self.x:.3f}, {self.y:.3f}) yaw "
                f"{math.degrees(self.yaw):.0f} deg")


@dataclass(frozen=True)
class Verdict:
    placement: Placement | None
    reason: str = ""  # one of REJECTIONS when rejected
    detail: str = ""


@dataclass
class Checker:
    """Placement tests for one scene and robot (the floor map is built once)."""

    layout: SceneLayout
    reach: ReachModel
    floor: ObstacleMap = field(init=False)
    _turns: dict[float, bool] = field(init=False, default_factory=dict)

    def __post_init__(self) -> None:
        self.floor = floor_map(self.layout.fixtures, self.reach.obstacle_band,
                               self.reach.resolution)

    def turns_to(self, yaw: float) -> bool:
        """Whether the task's base path can turn to ``yaw`` where the robot starts (after
        the straight escape of a start inside the margin): plan_base_path turns in place
        first, so without that turn no goal at this heading has a path. Asked of
        plan_base_path itself, with the goal at the start (or its escape) turned."""
        yaw = _wrap(yaw)
        key = round(yaw, 9)
        if key not in self._turns:
            r = self.reach
            here = r.start if r.footprint.free(self.floor, *r.start) else \
                escape_pose(self.floor, r.footprint, r.start)
            self._turns[key] = here is not None and plan_base_path(
                self.floor, r.footprint, r.start, (here[0], here[1], yaw)) is not None
        return self._turns[key]

    def check(self, label: str, support: str, x: float, y: float, yaw: float) -> Verdict:
        shape, sup = self.layout.objects[label], self.layout.support(support)
        fp = shape.footprint(x, y, yaw)
        if not sup.face.contains(fp.corners()):
            return Verdict(None, "off_support", f"the footprint is not inside {support}")
        grown = fp.grown(MARGIN_M).corners()
        top = sup.top_z + REST_GAP_M
        for f in self.layout.fixtures:
            if f.z[1] > sup.top_z + 1e-6 and f.z[0] < top + shape.height \
                    and overlap(grown, f.footprint.corners()):
                return Verdict(None, "fixture", f.name)
        for other in self.layout.objects.values():
            if other.label != label and overlap(
                    grown, other.footprint(other.home[0], other.home[1], other.home[3]).corners()):
                return Verdict(None, "object", other.label)
        z = shape.body_z(sup.top_z)
        robot = self._robot_within_margin(shape, x, y, z, yaw)
        if robot is not None:
            return Verdict(None, "robot", robot)
        base, detail = self.reaching_base(fp, top, shape.height)
        if base is None:
            return Verdict(None, "out_of_reach", detail)
        return Verdict(Placement(label, support, x, y, z, yaw, base))

    def _robot_within_margin(self, shape: ObjectShape, x: float, y: float, z: float,
                             yaw: float) -> str | None:
        """How close the object's box comes to the robot where it starts, if within
        MARGIN_M of a capsule (None: clear)."""
        a, b, radius = self.reach.start_capsules
        c, s = math.cos(yaw), math.sin(yaw)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        lo, hi = np.array(shape.lo), np.array(shape.hi)
        box = GeomFact(name=f"{shape.label} box", body=shape.body, kind="box",
                       size=tuple(float(v) for v in (hi - lo) / 2),  # type: ignore[arg-type]
                       pos=tuple(float(v) for v in np.array([x, y, z]) + rot @ ((lo + hi) / 2)),  # type: ignore[arg-type]
                       mat=tuple(float(v) for v in rot.ravel()), group=0)  # type: ignore[arg-type]
        least = float(capsule_clearances(a, b, radius, [box]).min(initial=math.inf))
        if least >= MARGIN_M:
            return None
        return (f"{least * 100:.1f} cm from the robot at its start" if least >= 0 else
                f"overlaps the robot at its start by {-least * 100:.1f} cm")

    def reaching_base(self, fp: Rect, bottom: float, height: float
                      ) -> tuple[tuple[float, float, float] | None, str]:
        """The first of the task's standoff candidates that is free, from which the IK
        reaches a grasp the task would try, and to which a base path leads; or None and
        how far the candidates got."""
        r = self.reach
        corners = fp.corners()
        lo, hi = corners.min(axis=0), corners.max(axis=0)
        centre = np.array([*(lo + hi) / 2, bottom + height / 2])
        # The lifted box: the object's voxels' bounding box, a voxel larger than it.
        extent = np.array([*(hi - lo), height]) + r.resolution
        overhead = self._overhead_free(lo, hi, bottom + height)
        # Reach is about where the hand goes, not whether the object fits: no refusal.
        gripper = dataclasses.replace(r.gripper, max_opening_m=10.0)
        counts: Counter[str] = Counter()
        for cand in standoff_candidates(centre[:2], np.array(r.start[:2]),
                                        r.standoff_distances, base_yaw=r.start[2]):
            # The task's first two tests: inside the mapped box, the footprint free.
            if not self.floor.contains(cand[0], cand[1]) \
                    or not r.footprint.free(self.floor, *cand):
                continue
            counts["free"] += 1
            if not self.turns_to(cand[2]):
                continue
            counts["turn"] += 1
            options = grasp_options(centre, extent, r.resolution, np.array(cand[:2]), gripper,
                                    overhead_free=overhead, tilts_rad=r.tilts_rad,
                                    pregrasp_m=r.pregrasp_m, lift_m=r.lift_m,
                                    side_pitches_rad=r.side_pitches_rad)
            if isinstance(options, GraspRefusal):
                continue
            bound = [g for g in options if within_reach_bound(r.arm, cand, g)]
            if not bound:
                continue
            counts["within the bound"] += 1
            # Both rolls of the hand, as the task tries them (the gripper is symmetric).
            if not any(ik_reaches(r.arm, r.q_home, cand,
                                  dataclasses.replace(g, closing=k * g.closing))
                       for g in bound for k in (1.0, -1.0)):
                continue
            counts["IK"] += 1
            if plan_base_path(self.floor, r.footprint, r.start,
                              (cand[0], cand[1], _wrap(cand[2]))) is None:
                continue
            return cand, ""
        return None, (f"of the task's standoffs: {counts['free']} free, {counts['turn']} at "
                      f"a heading the base can turn to at the start, "
                      f"{counts['within the bound']} within the reach bound, "
                      f"{counts['IK']} reached by the IK, none of them with a base path")

    def _overhead_free(self, lo: np.ndarray, hi: np.ndarray, top: float) -> bool:
        """The task's overhead test on the scene: no fixture over the object's box grown
        by a voxel, between a voxel and ``overhead_clearance_m`` above its top."""
        r = self.reach
        box = Rect(tuple((lo + hi) / 2), tuple((hi - lo) / 2 + r.resolution)).corners()
        z0, z1 = top + r.resolution, top + r.resolution + r.overhead_clearance_m
        return not any(f.z[1] > z0 and f.z[0] <= z1 and overlap(box, f.footprint.corners())
                       for f in self.layout.fixtures)


# -- many poses -------------------------------------------------------------------------------
@dataclass(frozen=True)
class Sampled:
    label: str
    seed: int | Sequence[int]
    kept: tuple[Placement, ...]
    rejected: dict[str, int]  # reason -> draws
    draws: int


def sample(checker: Checker, label: str, n: int, seed: int | Sequence[int],
           max_draws: int | None = None) -> Sampled:
    """Up to ``n`` kept placements of ``label``, drawn with ``default_rng(seed)`` (see the
    module doc); the same seed gives the same placements."""
    rng = np.random.default_rng(seed)
    sups = checker.layout.supports
    weights = np.array([s.face.area for s in sups])
    weights = weights / weights.sum()
    kept: list[Placement] = []
    rejected: Counter[str] = Counter()
    limit = max_draws if max_draws is not None else 100 * n
    draws = 0
    while len(kept) < n and draws < limit:
        draws += 1
        sup = sups[int(rng.choice(len(sups), p=weights))]
        u, v = rng.uniform(-1.0, 1.0, size=2)
        yaw = float(rng.uniform(-math.pi, math.pi))
        c, s = math.cos(sup.face.yaw), math.sin(sup.face.yaw)
        du, dv = u * sup.face.half[0], v * sup.face.half[1]
        x = sup.face.centre[0] + c * du - s * dv
        y = sup.face.centre[1] + s * du + c * dv
        verdict = checker.check(label, sup.name, float(x), float(y), yaw)
        if verdict.placement is None:
            rejected[verdict.reason] += 1
        else:
            kept.append(verdict.placement)
    return Sampled(label, seed, tuple(kept), dict(rejected), draws)


# -- the scene copy ---------------------------------------------------------------------------
def write_scene(src: Path, dest: Path, scene_name: str, body: str, p: Placement) -> Path:
    """A copy of the scenes folder ``src`` at ``dest`` whose scene MJCF has ``body`` at the
    placement (pos and a yaw quat on its opening tag); fails if the tag is not found."""
    from openral_cfg.description.scene import load_scene, scene_path

    shutil.copytree(src, dest)
    mjcf = dest / load_scene(scene_path(dest, scene_name)).mjcf
    text = mjcf.read_text(encoding="utf-8")
    tag = re.compile(r'<body\s[^>]*name="' + re.escape(body) + r'"[^>]*>')
    found = tag.search(text)
    if found is None:
        raise ValueError(f"{mjcf}: no <body name={body!r}>")
    old = found.group(0)
    new = re.sub(r'\s(pos|quat|euler|axisangle|xyaxes|zaxis)="[^"]*"', "", old)
    q = (math.cos(p.yaw / 2), 0.0, 0.0, math.sin(p.yaw / 2))
    attrs = (f' pos="{p.x:.6f} {p.y:.6f} {p.z:.6f}"'
             f' quat="{q[0]:.8f} {q[1]:.8f} {q[2]:.8f} {q[3]:.8f}"')
    new = new[:-1] + attrs + ">" if not new.endswith("/>") else new[:-2] + attrs + "/>"
    mjcf.write_text(text[:found.start()] + new + text[found.end():], encoding="utf-8")
    return dest


def json_of(p: Placement) -> dict[str, Any]:
    return {"support": p.support, "x": round(p.x, 4), "y": round(p.y, 4),
            "z": round(p.z, 5), "yaw_deg": round(math.degrees(p.yaw), 2),
            "base": [round(p.base[0], 3), round(p.base[1], 3),
                     round(math.degrees(p.base[2]), 1)]}
