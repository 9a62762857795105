"""Measure the kernel's capsules at home against a scene, at each of its start poses.

The input of the compiler's step-1 E-stop prediction (compiler/start_check.py, OR455).
The robot is placed as the simulator places it (runtime/sim_world.py): the robot MJCF's
world frame at the start pose, its base body where MuJoCo puts it at qpos0 (with any
home value of a base joint applied through robot.yaml's chain); the arm is at
``sim.home_joint_positions`` (other joints at 0) and its capsules are where the kernel's
own FK (kinematics.py) puts them. The scene's geometry is every geom the depth camera
renders (visual groups 0-2, whether or not it collides in MuJoCo: a voxel is made of
what the camera sees), objects included at their resting pose.

MuJoCo runs only to extract the MJCF facts (description/mjcf.py, cached per file text).
The result itself is cached too (facts_cache kind ``start_clearance``), keyed by the
scene files' and the robot's bytes, so a warm `plan` reads a small JSON file and
imports neither MuJoCo nor numpy nor the runtime.
"""

from __future__ import annotations

import json
import posixpath
from pathlib import Path, PurePosixPath
from typing import Any

from pydantic import ValidationError

from openral_cfg import facts_cache
from openral_cfg.compiler.start_check import CapsuleClearance, SceneClearance, StartClearance
from openral_cfg.description.models import MjcfFacts, RobotDescription

_KIND = "start_clearance"
_ALGORITHM = "1"  # bump when what is measured (or how) changes
_VISIBLE_GROUPS = (0, 1, 2)  # mjvOption's default geomgroup: what the cameras render
_MAX_SCENE_BYTES = 256 * 1024  # runtime/scene.py's bound (not imported: see module doc)


def robot_name_for_scene(description_path: str, sim_mjcf: str) -> str:
    """The key of a scene's robot_start_overrides: the robot folder, as mujoco_sim uses."""
    mjcf = posixpath.normpath(posixpath.join(posixpath.dirname(description_path), sim_mjcf))
    return PurePosixPath(mjcf).parts[0]


def measure(description: RobotDescription, mjcf: MjcfFacts, robots_dir: Path,
            description_path: str, scene: str, scenes: Path) -> SceneClearance | None:
    """The clearances, or None when they cannot be measured (no such scene file, a scene
    or MJCF that does not load): the prediction is then silent, and the run reports what
    is wrong with the files as it always has."""
    if description.sim is None or not description.collision_geometry:
        return None
    yaml_path = scenes / f"{scene}.yaml"
    try:
        robot_text = (robots_dir.resolve() / mjcf.path).read_text(encoding="utf-8")
        scene_bytes = yaml_path.read_bytes()
        if len(scene_bytes) > _MAX_SCENE_BYTES:
            return None
        scene_text = _scene_mjcf_text(yaml_path, scene_bytes)
    except (OSError, UnicodeDecodeError):
        return None
    robot_name = robot_name_for_scene(description_path, description.sim.mjcf)
    inputs = json.dumps([
        _ALGORITHM, robot_name, description.base_frame, description.sim.base_body,
        description.sim.home_joint_positions,
        [j.model_dump(mode="json") for j in description.joints],
        [g.model_dump(mode="json") for g in description.collision_geometry]],
        sort_keys=True)
    key = facts_cache.key_of(_KIND, scene_bytes.decode("utf-8", "replace"),
                             scene_text or "", robot_text, inputs)
    stored = facts_cache.get(_KIND, key)
    if stored is not None:
        try:
            return SceneClearance.model_validate(stored["clearance"])
        except (KeyError, TypeError, ValidationError):
            pass  # someone else's shape: measure again
    found = _measure(description, robot_text, yaml_path, robot_name)
    if found is not None:
        facts_cache.put(_KIND, key, {"clearance": found.model_dump(mode="json")})
    return found


def _scene_mjcf_text(yaml_path: Path, scene_bytes: bytes) -> str | None:
    """The text of the MJCF the scene YAML names (for the cache key); None if the YAML
    does not name a plain file (the full load below then says no)."""
    import yaml

    try:
        data = yaml.safe_load(scene_bytes.decode("utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError):
        return None
    name = data.get("mjcf") if isinstance(data, dict) else None
    if not isinstance(name, str) or "/" in name or "\\" in name or not name.endswith(".xml"):
        return None
    return (yaml_path.parent / name).read_text(encoding="utf-8")


def _measure(description: RobotDescription, robot_text: str, yaml_path: Path,
             robot_name: str) -> SceneClearance | None:
    import numpy as np

    from openral_cfg.description.mjcf import compile_mjcf
    from openral_cfg.description.scene import SceneError, load_scene
    from openral_cfg.geometry import make_transform, rot_z
    from openral_cfg.model.capsule_distance import capsule_clearances
    from openral_cfg.model.kinematics import CapsuleSet, KinematicTree

    assert description.sim is not None
    try:
        scene = load_scene(yaml_path)
        scene_c = compile_mjcf((yaml_path.parent / scene.mjcf).read_text(encoding="utf-8"))
    except (SceneError, OSError, UnicodeDecodeError):
        return None
    robot_c = compile_mjcf(robot_text)
    if isinstance(scene_c, str) or isinstance(robot_c, str):
        return None
    base = robot_c.body_poses.get(description.sim.base_body)
    if base is None:
        return None
    try:
        tree = KinematicTree(description.joints, description.base_frame)
        capsules = CapsuleSet(description.collision_geometry, tree)
    except ValueError:  # a capsule on a link the tree does not reach: lint's to report
        return None
    q = _home(tree, description.sim.home_joint_positions)
    poses = tree.link_poses(q)
    a_base, b_base = capsules.segments(poses)
    root_from_base = make_transform(np.array(base.mat).reshape(3, 3), base.pos)
    root_from_base = root_from_base @ _home_base_motion(description, tree, poses)
    geoms = [g for g in scene_c.geoms if g.group in _VISIBLE_GROUPS]
    starts = [(None, scene.start_for(robot_name))]
    starts += [(name, scene.start_poses[name]) for name in sorted(scene.start_poses)]
    measured = []
    for name, pose in starts:
        world_from_root = make_transform(rot_z(np.deg2rad(pose.yaw_deg)), pose.xyz)
        t = world_from_root @ root_from_base
        a = a_base[0] @ t[:3, :3].T + t[:3, 3]
        b = b_base[0] @ t[:3, :3].T + t[:3, 3]
        clear = capsule_clearances(a, b, capsules.radius, geoms)
        measured.append(StartClearance(name=name, pose=pose,
                                       capsules=_per_link(capsules.links, clear, geoms)))
    return SceneClearance(scene=scene.name, starts=tuple(measured))


def _home(tree: Any, home: dict[str, float]) -> Any:
    import numpy as np

    q = np.zeros((1, len(tree.movable_names)))
    for name, value in home.items():
        col = tree.column(name)
        if col is not None:
            q[0, col] = value
    return q


def _home_base_motion(description: RobotDescription, tree: Any, poses: Any) -> Any:
    """T_base(q=0)_from_base(home): the base moved by home values of base joints, through
    robot.yaml's chain to the root link (fixed in the MJCF's world). Identity when home
    leaves the base joints at 0, which is the usual case."""
    import numpy as np

    from openral_cfg.model.kinematics import _invert_batch

    moved = any(j.role == "base" and description.sim is not None
                and description.sim.home_joint_positions.get(j.name, 0.0) != 0.0
                for j in description.joints)
    children = {j.child_link for j in description.joints}
    roots = [n for n in tree.link_names if n not in children]
    if not moved or len(roots) != 1:
        return np.eye(4)
    root = tree.link_index[roots[0]]
    zero = tree.link_poses(np.zeros((1, len(tree.movable_names))))
    return zero[0, root] @ _invert_batch(poses[:, root])[0]


def _per_link(links: tuple[str, ...], clear: Any, geoms: list[Any]
              ) -> tuple[CapsuleClearance, ...]:
    """The least clearance of each link's capsules, links in capsule order."""
    best: dict[str, CapsuleClearance] = {}
    for g, link in enumerate(links):
        if clear.shape[1] == 0:
            continue
        j = int(clear[g].argmin())
        value = float(clear[g, j])
        if link not in best or value < best[link].clearance_m:
            best[link] = CapsuleClearance(link=link, clearance_m=value, nearest=geoms[j].shown)
    return tuple(best.values())
