"""Robot name -> RuntimePlan: the stage composition shared by `plan`, `run` and the
benchmarks (resolve the robot inside robots-dir, lint, compile, check the scene).

Kept out of the compiler so the compiler stays a pure function of its typed input; this
module is the one place that decides how a robot on disk becomes that input.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from openral_cfg.compiler.compile import compile_plan
from openral_cfg.compiler.plan import RobotsDirOrigin, RuntimePlan
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.description.models import ROS_NAME_PATTERN, RobotDescription
from openral_cfg.diagnostics import Diagnostic, diag, has_errors
from openral_cfg.lint.pipeline import ROBOT_FILE, lint_file
from openral_cfg.resources import DEFAULT_SCENE, RobotsDir
from openral_cfg.resources import robots_dir as default_robots_dir
from openral_cfg.resources import scenes_dir as default_scenes_dir

__all__ = ["DEFAULT_SCENE", "Compiled", "compile_robot", "resolve_robot", "scene_problem"]

SCENE_SUFFIXES = (".xml", ".yaml")
_NAME = re.compile(ROS_NAME_PATTERN)


@dataclass(frozen=True)
class ResolvedRobot:
    file: Path
    robots_dir: Path
    description_path: str  # relative to robots_dir, "/"-separated: goes into the plan
    origin: RobotsDirOrigin = "given"


@dataclass(frozen=True)
class Compiled:
    """``plan`` is None when lint or compile found errors. ``diagnostics`` holds the
    errors then, and otherwise the lint warnings and the compiler's own findings."""

    plan: RuntimePlan | None
    diagnostics: tuple[Diagnostic, ...]
    robots_dir: Path
    scenes_dir: Path | None = None
    origin: RobotsDirOrigin = "given"


def is_path_argument(robot: str) -> bool:
    return "/" in robot or "\\" in robot or robot.endswith(".yaml")


def resolve_robot(robot: str, robots_dir: Path | None) -> ResolvedRobot | Diagnostic:
    """A NAME is <robots-dir>/<NAME>/robot.yaml and must resolve inside robots-dir
    (after symlinks); a PATH names a robot.yaml, anchored at --robots-dir if given, else
    at the robot folder's parent, and must resolve inside that anchor too."""
    origin: RobotsDirOrigin = "given"
    if robots_dir is not None and not robots_dir.is_dir():
        return _no_robots_dir(robots_dir)
    if is_path_argument(robot):
        file = Path(robot)
        if file.is_dir():  # a robot folder stands for its robot.yaml
            file = file / ROBOT_FILE
        root = robots_dir if robots_dir is not None else file.parent.parent
        shown = str(root)
    else:
        chosen: RobotsDir = default_robots_dir(robots_dir)
        root, origin, shown = chosen.path, chosen.origin, chosen.describe()
        if not _NAME.match(robot):
            return _not_found(robot, f"{robot!r} is not a ROS name", root, shown)
        file = root / robot / ROBOT_FILE
    resolved, anchor = file.resolve(), root.resolve()
    if not resolved.is_relative_to(anchor):
        return _not_found(robot, f"{robot!r} resolves outside {shown}", root, shown)
    if not resolved.is_file() and is_path_argument(robot):
        return diag("OR413", f"no such file {file}", path=ROBOT_FLAG)
    if not resolved.is_file():
        return _not_found(robot, f"no {ROBOT_FILE} for {robot!r} in {shown}", root, shown)
    return ResolvedRobot(
        file=file, robots_dir=root, description_path=resolved.relative_to(anchor).as_posix(),
        origin=origin,
    )


# OR413 is about the --robot value, not about a file: the flag is its location.
ROBOT_FLAG = "--robot"


def _not_found(robot: str, message: str, root: Path, shown: str) -> Diagnostic:
    """``shown`` names the robots dir as the user knows it (``./robots``, ``the bundled
    examples`` or the path given)."""
    from openral_cfg.wording import known_hint

    known = [p.parent.name for p in root.glob(f"*/{ROBOT_FILE}")] if root.is_dir() else []
    if known:
        hint = known_hint(robot, known, f"robots in {shown}")
    else:
        hint = (f"{shown} holds no robot folders (NAME/{ROBOT_FILE}); `openral examples copy "
                "DIR` writes two to start from")
    return diag("OR413", message, path=ROBOT_FLAG, hint=hint)


def _no_robots_dir(given: Path) -> Diagnostic:
    what = "is not a folder" if given.exists() else "does not exist"
    return diag("OR413", f"{given} {what}", path="--robots-dir",
                hint="`openral examples copy DIR` writes DIR/robots to start from; without "
                "--robots-dir, ./robots is used if it exists, else the bundled examples")


def scene_problem(scene: str | None, scenes: Path, path: str,
                  required: bool = False) -> Diagnostic | None:
    """OR415 for a scene that is not in the scenes folder. `plan` only checks when that
    folder exists (a plan can be compiled where its scenes are not); `run` needs the file
    and passes ``required``."""
    if scene is None or (not required and not scenes.is_dir()):
        return None
    if any((scenes / f"{scene}{suffix}").is_file() for suffix in SCENE_SUFFIXES):
        return None
    from openral_cfg.wording import known_hint

    if not scenes.is_dir():
        hint = (f"{scenes} does not exist; give --scenes-dir DIR, or put scenes/ beside the "
                "robots dir")
    else:
        known = {p.stem for p in scenes.iterdir() if p.suffix in SCENE_SUFFIXES}
        hint = known_hint(scene, known, f"scenes in {scenes}")
    return diag("OR415", f"unknown scene {scene!r}", path=path, hint=hint)


def start_problem(scene: str | None, start: str, scenes: Path, path: str) -> list[Diagnostic]:
    """OR452 unless ``start`` is one of the scene's named start poses."""
    from openral_cfg.description.scene import SceneError, load_scene, scene_path

    if scene is None:
        return [diag("OR452", f"--start {start} needs a scene", path=path,
                     hint="drop --start, or give the robot a sim block and a scene")]
    try:
        names = sorted(load_scene(scene_path(scenes, scene)).start_poses)
    except SceneError as exc:
        return [diag("OR602", str(exc), path=path)]
    if start in names:
        return []
    from openral_cfg.wording import known_hint

    return [diag("OR452", f"scene {scene} has no start pose {start!r}", path=path,
                 hint=known_hint(start, names, f"start poses in {scene}"))]


def label_problems(label: str, flag: str, scene: str | None, scenes: Path,
                   path: str) -> list[Diagnostic]:
    """OR454 unless some class of the detector can match ``label``. In sim the detector's
    classes are the labels of the scene's objects (the segmentation is labelled from
    them, runtime/sim_world.py), so they are known before anything runs. Without a scene
    (a hardware plan) the classes are the real detector's, unknown here: no finding."""
    from openral_cfg.description.scene import SceneError, load_scene, scene_path
    from openral_cfg.labels import matching_labels

    if scene is None or not scene_path(scenes, scene).is_file():
        return []
    try:
        labels = [o.label for o in load_scene(scene_path(scenes, scene)).objects]
    except SceneError as exc:
        return [diag("OR602", str(exc), path=path)]
    if matching_labels(label, labels):
        return []
    known = ", ".join(sorted(labels)) or "none"
    return [diag("OR454", f"{flag} {label}: no object of scene {scene} is labelled like "
                 f"{label!r}, so the detector can never report it", path=path,
                 hint=f"labels the detector knows in {scene}: {known} (a label matches "
                 "exactly or as part of one, case-insensitively)")]


def recall_problems(label: str, detector_on: bool, scene: str | None, scenes: Path,
                    path: str) -> list[Diagnostic]:
    """`run --recall LABEL`: OR453 without the detector (the world state it recalls from
    would stay empty), else OR454 for a label no detector class matches."""
    if not detector_on:
        return [diag("OR453", f"--recall {label} needs the object detector: without it "
                     "the world state holds no objects and nothing can be recalled",
                     path=path, hint="pass --enable-octomap --enable-object-detector")]
    return label_problems(label, "--recall", scene, scenes, path)


def _voxel_check_wanted(description: RobotDescription, options: LaunchOptions) -> bool:
    """Whether the plan can turn the kernel's voxel check on (the compiler decides; this
    only spares measuring clearances for plans that cannot have it)."""
    return (options.enable_octomap and options.enable_octomap_kernel_check
            and description.sim is not None and description.has_capsules)


def compile_robot(robot: str, robots_dir: Path | None, options: LaunchOptions,
                  scene_given: bool = False, scenes_dir: Path | None = None,
                  require_scene: bool = False) -> Compiled:
    """resolve -> lint -> compile. Without an explicit scene a robot with no MJCF gets
    none (there is nothing to place), a simulated one the options' scene. The scene is
    looked up in ``scenes_dir`` (default: scenes/ beside the robots dir)."""
    resolved = resolve_robot(robot, robots_dir)
    if isinstance(resolved, Diagnostic):
        fallback = default_robots_dir(robots_dir)
        return Compiled(None, (resolved,), fallback.path, origin=fallback.origin)
    linted = lint_file(resolved.file, resolved.robots_dir)
    if has_errors(linted.diagnostics) or linted.description is None:
        refusal = diag(
            "OR414",
            f"{resolved.description_path} has lint errors; no plan compiled",
            path=resolved.description_path,
            hint=f"run `openral lint {resolved.file}`",
        )
        return Compiled(None, (*linted.diagnostics, refusal), resolved.robots_dir,
                        origin=resolved.origin)
    description = linted.description
    if not scene_given and description.sim is None:
        options = options.model_copy(update={"scene": None})
    scenes = default_scenes_dir(scenes_dir, resolved.robots_dir)
    unknown = scene_problem(options.scene, scenes, resolved.description_path, require_scene)
    clearance = None
    if unknown is None and _voxel_check_wanted(description, options) \
            and linted.mjcf is not None and options.scene is not None:
        from openral_cfg.start_clearance import measure

        clearance = measure(description, linted.mjcf, resolved.robots_dir,
                            resolved.description_path, options.scene, scenes)
    result = compile_plan(description, linted.mjcf, options, resolved.description_path,
                          source_format=linted.source_format,
                          robots_dir_origin=resolved.origin, start_clearance=clearance,
                          description_hash=linted.digest)
    # Lint warnings travel with the plan; info findings are for `openral lint` to show.
    found = [d for d in linted.diagnostics if d.severity == "warning"]
    found.extend(result.diagnostics)
    if unknown is not None and description.sim is not None:
        found.append(unknown)
    else:
        if options.start is not None:
            found += start_problem(options.scene, options.start, scenes,
                                   resolved.description_path)
        if options.grab is not None and options.enable_object_detector:
            # Without the detector OR450 already says why nothing could be grabbed.
            found += label_problems(options.grab, "--grab", options.scene, scenes,
                                    resolved.description_path)
    plan = None if result.plan is None or has_errors(found) else result.plan
    return Compiled(plan, tuple(found), resolved.robots_dir, scenes, resolved.origin)
