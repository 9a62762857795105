"""Compose a robot into a scene with MuJoCo's model-editing API and index the result.

The scene MJCF and the robot MJCF are each parsed into an ``MjSpec``; the robot is
attached to a frame on the scene's worldbody at the scene's start pose. Editing specs
(instead of pasting XML) keeps defaults, assets and relative paths of both files intact.

Names: MuJoCo needs unique names per element type. If the robot shares no name with the
scene it is attached without a prefix and every element keeps its own name. Otherwise it
is attached with the prefix ``"<robot>/"``. Either way components never spell compiled
names: they ask ``SimWorld.joint_id("panda_joint1")`` etc. with the robot MJCF's own
names, which the world maps through the prefix.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from openral_cfg.description.mjcf_guard import mjcf_problems
from openral_cfg.description.scene import Pose2D, SceneDescription, SceneError, load_scene

# Spec element lists whose names share one namespace per type in a compiled model.
_NAMED_LISTS = (
    "bodies", "geoms", "joints", "sites", "cameras", "lights", "actuators", "sensors",
    "tendons", "equalities", "materials", "meshes", "textures", "hfields", "keys",
    "excludes", "pairs", "numerics", "texts", "tuples", "flexes", "skins",
)
_UNPREFIXED_WARNING = "Attaching a spec with an empty prefix"
_LOOKUP_TYPES = {
    "body": (mujoco.mjtObj.mjOBJ_BODY, "bodies"),
    "joint": (mujoco.mjtObj.mjOBJ_JOINT, "joints"),
    "camera": (mujoco.mjtObj.mjOBJ_CAMERA, "cameras"),
    "actuator": (mujoco.mjtObj.mjOBJ_ACTUATOR, "actuators"),
    "site": (mujoco.mjtObj.mjOBJ_SITE, "sites"),
}


class SimCompositionError(RuntimeError):
    """The scene or robot MJCF could not be loaded or compiled; names the file(s)."""


def _names(spec: mujoco.MjSpec) -> dict[str, set[str]]:
    out = {lst: {e.name for e in getattr(spec, lst) if e.name} for lst in _NAMED_LISTS}
    out["bodies"].discard("world")  # every spec has it; attach merges, never duplicates it
    return out


MAX_MJCF_BYTES = 4 * 1024 * 1024


def _load_spec(path: Path, role: str) -> mujoco.MjSpec:
    """Parse and compile one file alone, so any error is pinned to that file. The text is
    read once and passed through the same guard lint applies (no file references, bounded
    textures and replication), and MuJoCo compiles exactly that text."""
    try:
        if not path.is_file() or path.stat().st_size > MAX_MJCF_BYTES:
            raise SimCompositionError(f"{path}: the {role} MJCF is missing, not a regular "
                                      f"file, or over {MAX_MJCF_BYTES} bytes")
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SimCompositionError(f"{path}: cannot read the {role} MJCF: {exc}") from exc
    problems = mjcf_problems(text)
    if problems:
        raise SimCompositionError(f"{path}: the {role} MJCF is refused: {problems[0]}")
    try:
        spec = mujoco.MjSpec.from_string(text)
        spec.compile()
    except (ValueError, RuntimeError) as exc:
        raise SimCompositionError(f"{path}: MuJoCo rejected the {role} MJCF: {exc}") from exc
    return spec


def _subtree_mask(parent_ids: np.ndarray, roots: Iterable[int]) -> np.ndarray:
    """Boolean mask of the bodies under (and including) ``roots``. MuJoCo numbers every
    body after its parent, so one pass in id order propagates membership down the tree."""
    mask = np.zeros(parent_ids.shape[0], dtype=bool)
    mask[list(roots)] = True
    for b in range(1, parent_ids.shape[0]):
        mask[b] |= mask[parent_ids[b]]
    return mask


@contextmanager
def _quiet_unprefixed_attach() -> Iterator[None]:
    """MuJoCo warns that an unprefixed attach cannot be saved back to one XML. We never
    save the composition and only go unprefixed when names are unique, so drop that one
    message (printed by the C library, hence the user-warning hook); others pass on."""
    previous = mujoco.get_mju_user_warning()

    def handler(msg: str) -> None:
        if not msg.startswith(_UNPREFIXED_WARNING):
            warnings.warn(f"MuJoCo: {msg}", RuntimeWarning, stacklevel=2)

    mujoco.set_mju_user_warning(handler)
    try:
        with warnings.catch_warnings():  # the bindings repeat it as a Python warning
            warnings.filterwarnings("ignore", message=_UNPREFIXED_WARNING)
            yield
    finally:
        mujoco.set_mju_user_warning(previous)


def _yaw_quat(yaw_deg: float) -> list[float]:
    half = math.radians(yaw_deg) / 2.0
    return [math.cos(half), 0.0, 0.0, math.sin(half)]


@dataclass
class SimWorld:
    model: mujoco.MjModel
    data: mujoco.MjData
    scene: SceneDescription | None  # None: the robot alone in an empty world
    robot_prefix: str
    robot_names: dict[str, frozenset[str]]  # lookup type -> the robot MJCF's own names
    robot_body_mask: np.ndarray  # (nbody,) bool
    robot_geom_ids: np.ndarray  # sorted int32 geom ids on the robot's bodies
    objects: dict[str, int]  # label -> body id
    geom_label_ids: np.ndarray  # (ngeom,) int32: k for geoms of scene object k, else 0
    labels: dict[int, str]  # k -> label (k >= 1, scene order)

    # -- name lookups (robot MJCF names) --------------------------------------------
    def robot_id(self, kind: str, name: str) -> int:
        obj, _ = _LOOKUP_TYPES[kind]
        if name not in self.robot_names[kind]:
            raise KeyError(f"the robot MJCF has no {kind} named {name!r}")
        return int(mujoco.mj_name2id(self.model, obj, self.robot_prefix + name))

    def joint_id(self, name: str) -> int:
        return self.robot_id("joint", name)

    def body_id(self, name: str) -> int:
        return self.robot_id("body", name)

    def camera_id(self, name: str) -> int:
        return self.robot_id("camera", name)

    def position_actuator(self, joint_id: int) -> int | None:
        """The position servo driving ``joint_id`` (affine bias -kp·q), if any."""
        m = self.model
        hits = np.flatnonzero(
            (m.actuator_trntype == mujoco.mjtTrn.mjTRN_JOINT)
            & (m.actuator_trnid[:, 0] == joint_id)
            & (m.actuator_biastype == mujoco.mjtBias.mjBIAS_AFFINE)
            & (m.actuator_dyntype != mujoco.mjtDyn.mjDYN_INTEGRATOR)
            & (m.actuator_biasprm[:, 1] < 0)
        )
        return int(hits[0]) if hits.size else None

    # -- ground truth ---------------------------------------------------------------
    def ground_truth(self) -> dict[str, np.ndarray]:
        """label -> world xyz of the object's geometric centre: the centre of the
        world-axis-aligned box around all its geoms' bounding boxes. That is what the
        lifter estimates (the centre of the voxels it sees), whereas the body origin
        (``xpos``) can sit anywhere, e.g. at a mug's base."""
        m, d = self.model, self.data
        signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1], indexing="ij")).reshape(3, 8).T
        out: dict[str, np.ndarray] = {}
        for k, label in self.labels.items():
            gids = np.flatnonzero(self.geom_label_ids == k)
            if gids.size == 0:
                out[label] = d.xpos[self.objects[label]].copy()
                continue
            centre, half = m.geom_aabb[gids, :3], m.geom_aabb[gids, 3:]
            local = centre[:, None, :] + signs[None, :, :] * half[:, None, :]  # (g, 8, 3)
            rot = d.geom_xmat[gids].reshape(-1, 3, 3)
            world = np.einsum("gij,gkj->gki", rot, local) + d.geom_xpos[gids][:, None, :]
            flat = world.reshape(-1, 3)
            out[label] = (flat.min(axis=0) + flat.max(axis=0)) / 2.0
        return out


def compose(
    scene_yaml: Path | None,
    robot_mjcf: Path,
    robot_name: str,
    physics_dt: float | None = None,
    start: Pose2D | None = None,
    start_name: str | None = None,
) -> SimWorld:
    """Build the world for one run. ``start`` overrides the scene's start pose."""
    scene = load_scene(scene_yaml) if scene_yaml is not None else None
    scene_file = scene_yaml.parent / scene.mjcf if scene_yaml and scene else Path("<empty>")
    scene_spec = _load_spec(scene_file, "scene") if scene else mujoco.MjSpec()
    robot_spec = _load_spec(robot_mjcf, "robot")

    # Every top-level robot body must be named so the robot's subtree can be found again.
    for i, body in enumerate(robot_spec.worldbody.bodies):
        if not body.name:
            body.name = f"{robot_name}_root_{i}"
    scene_names, robot_names = _names(scene_spec), _names(robot_spec)
    clash = any(scene_names[k] & robot_names[k] for k in _NAMED_LISTS)
    prefix = f"{robot_name}/" if clash else ""
    roots = [prefix + b.name for b in robot_spec.worldbody.bodies]
    own = {kind: frozenset(robot_names[lst]) for kind, (_, lst) in _LOOKUP_TYPES.items()}

    if start_name is not None and scene is None:
        raise SimCompositionError(f"start pose {start_name!r} needs a scene")
    try:
        pose = start or (scene.start_for(robot_name, start_name) if scene else Pose2D())
    except SceneError as exc:
        raise SimCompositionError(str(exc)) from exc
    frame = scene_spec.worldbody.add_frame(pos=list(pose.xyz), quat=_yaw_quat(pose.yaw_deg))
    try:
        with _quiet_unprefixed_attach():
            scene_spec.attach(robot_spec, prefix=prefix, frame=frame)
            model = scene_spec.compile()
    except (ValueError, RuntimeError) as exc:
        raise SimCompositionError(
            f"{robot_mjcf} attached to {scene_file}: MuJoCo rejected the composition: {exc}"
        ) from exc
    if physics_dt is not None:
        model.opt.timestep = physics_dt
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)

    root_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in roots]
    robot_mask = _subtree_mask(model.body_parentid, root_ids)
    robot_geoms = np.flatnonzero(robot_mask[model.geom_bodyid]).astype(np.int32)

    objects: dict[str, int] = {}
    geom_label = np.zeros(model.ngeom, dtype=np.int32)
    labels: dict[int, str] = {}
    for k, obj in enumerate(scene.objects if scene else (), start=1):
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, obj.body)
        if bid < 0:
            raise SimCompositionError(
                f"{scene_yaml}: object {obj.label!r} names body {obj.body!r}, "
                f"which {scene_file.name} does not have"
            )
        objects[obj.label] = bid
        labels[k] = obj.label
        geom_label[_subtree_mask(model.body_parentid, [bid])[model.geom_bodyid]] = k

    return SimWorld(
        model=model, data=data, scene=scene, robot_prefix=prefix, robot_names=own,
        robot_body_mask=robot_mask, robot_geom_ids=robot_geoms, objects=objects,
        geom_label_ids=geom_label, labels=labels,
    )
