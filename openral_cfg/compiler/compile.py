"""compile_plan: RobotDescription + MjcfFacts + LaunchOptions -> sealed RuntimePlan.

Pure and deterministic: no files, no clock, no MuJoCo. Every rejection is collected and
returned together (the user fixes them in one pass), and a rejected compile returns no
plan at all, so there is nothing half-valid to render or run.
"""

from __future__ import annotations

from dataclasses import dataclass

from pydantic import ValidationError

from openral_cfg import kinds
from openral_cfg.compiler.graph import build_nodes, check_graph, external_topics, topic_table
from openral_cfg.compiler.overrides import ParsedOverrides, parse_overrides
from openral_cfg.compiler.pipeline import pipeline_plan
from openral_cfg.compiler.plan import ComponentNode, RobotRef, RobotsDirOrigin, RuntimePlan, seal
from openral_cfg.compiler.start_check import SceneClearance, start_pose_findings
from openral_cfg.contracts.options import LaunchOptions
from openral_cfg.description.models import MjcfFacts, RobotDescription, SensorSpec, SourceFormat
from openral_cfg.diagnostics import Diagnostic, diag, has_errors
from openral_cfg.kinds import cameras as cam
from openral_cfg.kinds import octomap_server
from openral_cfg.kinds.spec import NodeInputs
from openral_cfg.safety.params import KernelPosture
from openral_cfg.safety.posture import (
    baseline_violations,
    decide_posture,
    hand_links,
    testable_link_pairs,
)


@dataclass(frozen=True)
class CompileResult:
    plan: RuntimePlan | None
    diagnostics: tuple[Diagnostic, ...]

    @property
    def ok(self) -> bool:
        return self.plan is not None


def compile_plan(
    description: RobotDescription,
    mjcf: MjcfFacts | None,
    options: LaunchOptions,
    description_path: str,
    source_format: SourceFormat = "openral-cfg/1",
    robots_dir_origin: RobotsDirOrigin = "working_dir",
    start_clearance: SceneClearance | None = None,
    description_hash: str = "",
) -> CompileResult:
    """The sealed plan, or None with every error found. ``description_path`` is relative
    to the robots dir ("panda_mobile/robot.yaml") and is the path of every diagnostic.
    ``start_clearance`` (measured from the scene by the caller) lets the compiler predict
    a step-1 E-stop of the voxel check (OR455); without it nothing is predicted.
    ``description_hash`` (description/digest.py, of the files the caller read) is
    recorded in the plan for the runtime to re-check."""
    path = description_path
    derivation = cam.derive_cameras(description, mjcf)
    cloud = cloud_source(description, mjcf)
    found = flag_rejections(description, options, derivation, cloud, path)
    overrides = parse_overrides(options.overrides, present_kinds(description, options), path)
    found += overrides.diagnostics
    posture, posture_found = kernel_posture(description, options, overrides, path)
    found += posture_found
    found += self_collision_coverage(description, path)
    if has_errors(found) or posture is None:
        return _rejected(found)

    inputs = NodeInputs(
        description=description,
        mjcf=mjcf,
        options=options,
        path=path,
        cameras=derivation,
        cloud_source=cloud,
        tfs=cam.tf_broadcasts(description, mjcf, derivation),
        posture=posture,
    )
    nodes, node_found = build_nodes(inputs, overrides.params)
    found += node_found
    found += ros2_octomap_differences(nodes, path)
    found += start_pose_findings(start_clearance, posture, octomap_resolution(nodes),
                                 options.start, path)
    external = external_topics(inputs)
    found += check_graph(nodes, external, path)
    topics, type_found = topic_table(nodes, path) if not has_errors(found) else ((), [])
    found += type_found
    pipeline, pipeline_found = pipeline_plan(nodes, options, posture, cloud, path)
    found += pipeline_found
    if has_errors(found):
        return _rejected(found)

    warnings = tuple(sorted(found, key=Diagnostic.sort_key))
    plan = RuntimePlan(
        robot=RobotRef(
            name=description.name,
            description_path=path,
            robots_dir_origin=robots_dir_origin,
            embodiment_kind=description.embodiment_kind,
            base_frame=description.base_frame,
            odom_frame=description.odom_frame,
            map_frame=description.map_frame,
            source_format=source_format,
            description_hash=description_hash,
        ),
        options=options,
        scene=options.scene,
        detection_camera=derivation.detection,
        rejected_cameras=derivation.rejected,
        liftable_cameras=tuple(s.name for s in derivation.liftable),
        tf_broadcasts=inputs.tfs,
        kernel=posture,
        components=tuple(nodes),
        external_topics=external,
        topics=topics,
        diagnostics=warnings,
        pipeline=pipeline,
    )
    return CompileResult(plan=seal(plan), diagnostics=warnings)


# octomap_server's OcTree keeps OctoMap's default occupancy threshold; it has no parameter.
ROS2_OCTOMAP_THRESHOLD = 0.5


def ros2_octomap_differences(nodes: list[ComponentNode], path: str) -> list[Diagnostic]:
    """OR462: the real octomap_server cannot honour the plan's occupancy threshold."""
    found: list[Diagnostic] = []
    for node in nodes:
        p = node.params
        if (
            octomap_server.uses_ros2_octomap(node)
            and p.get("occupancy_threshold") != ROS2_OCTOMAP_THRESHOLD
        ):
            found.append(
                diag(
                    "OR462",
                    f"the real {node.kind} has no occupancy_threshold parameter and uses "
                    f"{ROS2_OCTOMAP_THRESHOLD}, not {p.get('occupancy_threshold')}; a ROS 2 "
                    "launch of this plan builds a map with that threshold",
                    path=path,
                    hint=f"--set {node.kind}.occupancy_threshold={ROS2_OCTOMAP_THRESHOLD} "
                    "to make the in-process run agree with it",
                )
            )
    return found


def octomap_resolution(nodes: list[ComponentNode]) -> float | None:
    """The voxel size the map (and so the kernel's grid) is built at, after any --set."""
    node = next((n for n in nodes if n.kind == octomap_server.KIND.name), None)
    return None if node is None else float(node.params["resolution"])


def _rejected(found: list[Diagnostic]) -> CompileResult:
    return CompileResult(plan=None, diagnostics=tuple(sorted(found, key=Diagnostic.sort_key)))


# --- derivations ------------------------------------------------------------------------


def cloud_source(description: RobotDescription, mjcf: MjcfFacts | None) -> SensorSpec | None:
    """The depth sensor OctoMap integrates: the first one that something publishes
    (in sim: one the bridge can render; on hardware: the driver's)."""
    if description.sim is None:
        return next((s for s in description.sensors if s.modality == "depth"), None)
    return next((s for s in cam.bridged_cameras(description, mjcf) if s.modality == "depth"), None)


def present_kinds(description: RobotDescription, options: LaunchOptions) -> frozenset[str]:
    """The kinds a plan for this robot and these flags has, by each kind's presence rule
    (what a `--set` may name)."""
    return frozenset(k.name for k in kinds.KINDS if k.presence(description, options))


# --- rejections -------------------------------------------------------------------------


def flag_rejections(
    description: RobotDescription,
    options: LaunchOptions,
    derivation: cam.CameraDerivation,
    cloud: SensorSpec | None,
    path: str,
) -> list[Diagnostic]:
    """OR401, OR402, OR403, OR405, OR406, OR415: flag combinations this robot cannot run."""
    found: list[Diagnostic] = []
    if options.enable_object_detector and not options.enable_octomap:
        found.append(
            diag(
                "OR401",
                "--enable-object-detector needs a world voxel map to lift detections against, "
                "and OctoMap is off",
                path=path,
                hint="pass --enable-octomap, and --no-enable-octomap-kernel-check to keep the "
                "kernel's voxel check off",
            )
        )
    if options.enable_object_detector and derivation.detection is None:
        found.append(_no_liftable_camera(description, derivation, path))
    if options.enable_octomap and cloud is None:
        has_depth = any(s.modality == "depth" for s in description.sensors)
        found.append(
            diag(
                "OR403",
                "--enable-octomap needs a depth sensor to build the map"
                + (
                    ", and no depth sensor's metadata.mjcf_camera is in the MJCF"
                    if has_depth
                    else ", and the robot declares none"
                ),
                path=path,
                hint="add a depth sensor with metadata.mjcf_camera, or drop --enable-octomap",
            )
        )
    voxel_check_wanted = options.enable_octomap and options.enable_octomap_kernel_check
    if voxel_check_wanted and not description.has_capsules:
        if options.octomap_kernel_check_explicit:
            found.append(
                diag(
                    "OR405",
                    "--enable-octomap-kernel-check was given, but the robot declares no collision "
                    "capsules, so the kernel's capsule-vs-voxel check cannot run",
                    path=path,
                    hint="add capsule collision_geometry to robot.yaml, or pass "
                    "--no-enable-octomap-kernel-check",
                )
            )
        else:
            found.append(
                diag(
                    "OR406",
                    "OctoMap is on but the robot declares no collision capsules: the kernel runs "
                    "its baseline checks (envelope, self_collision) without the voxel check",
                    path=path,
                    hint="add capsule collision_geometry to robot.yaml to enable the voxel check",
                )
            )
    found += grab_rejections(description, options, path)
    if options.scene is not None and description.sim is None:
        found.append(
            diag(
                "OR415",
                f"scene {options.scene} requested, but robot {description.name} has no sim block "
                "(no MJCF to place into a scene)",
                path=path,
                hint="drop --scene, or add a sim: block with the robot's MJCF",
            )
        )
    return found


def grab_rejections(description: RobotDescription, options: LaunchOptions,
                    path: str) -> list[Diagnostic]:
    """OR450/OR451: `--grab` needs perception to recall from and a robot that can grab."""
    if options.grab is None:
        return []
    found = []
    if not (options.enable_object_detector and options.enable_octomap):
        found.append(diag("OR450", f"--grab {options.grab} needs the object detector and the "
                          "voxel map (the task recalls the object from the world state)",
                          path=path, hint="pass --enable-octomap --enable-object-detector"))
    roles = {j.role for j in description.joints if j.movable}
    missing = [r for r in ("arm", "gripper") if r not in roles]
    if missing:
        found.append(diag("OR451", f"--grab needs joints with role {' and '.join(missing)}; "
                          f"robot {description.name} has none", path=path,
                          hint="give the arm's and the gripper's joints their role in robot.yaml"))
    base = [j for j in description.joints if j.movable and j.role == "base"]
    if len(base) != 3:
        # The task drives a holonomic planar base (x, y, yaw) to a standoff; refusing here
        # keeps a robot it cannot drive from failing at run time.
        found.append(diag("OR451", f"--grab drives a planar base of 3 joints (x, y, yaw); "
                          f"robot {description.name} has {len(base)} base joint(s)", path=path,
                          hint="the grab task needs a mobile base with role: base joints"))
    return found


def _no_liftable_camera(
    description: RobotDescription, derivation: cam.CameraDerivation, path: str
) -> Diagnostic:
    reasons = "; ".join(f"{r.sensor}: {r.reason} ({r.detail})" for r in derivation.rejected)
    return diag(
        "OR402",
        "--enable-object-detector but the robot has no liftable RGB camera"
        + (f": {reasons}" if reasons else ": it declares no RGB camera"),
        path=path,
        hint="give one RGB camera a dedicated <camera>_optical_frame frame_id"
        + (" and a metadata.mjcf_camera that exists in the MJCF" if description.sim else ""),
    )


def self_collision_coverage(description: RobotDescription, path: str) -> list[Diagnostic]:
    """Say so when the baseline's self_collision check tests nothing: OR416 when robot.yaml
    allows every pair of its collision links, OR417 when there are fewer than two. Both
    are warnings, not refusals: two adjacent links that touch by design really have no
    pair to test, and only the author knows which case this is. The summary shows them."""
    links, pairs = testable_link_pairs(description.collision_geometry,
                                       description.allowed_collision_pairs)
    if links >= 2 and pairs == 0:
        return [diag("OR416", f"allowed_collision_pairs allows every pair of the {links} links "
                     "with collision geometry: the self-collision check would test nothing",
                     path=path, hint="allow only pairs that touch at rest (e.g. adjacent links)")]
    if links < 2:
        return [diag("OR417", f"collision geometry on {links} link(s): the self-collision "
                     "check has no pair to test", path=path,
                     hint="declare collision_geometry for the robot's links")]
    return []


def kernel_posture(
    description: RobotDescription,
    options: LaunchOptions,
    overrides: ParsedOverrides,
    path: str,
) -> tuple[KernelPosture | None, list[Diagnostic]]:
    """decide_posture, then the kernel knob overrides, then the baseline check (OR404)."""
    posture = decide_posture(
        options.enable_octomap,
        options.enable_octomap_kernel_check,
        description.has_capsules,
        description.safety,
        grasp_requested=options.grab is not None,
        grasp_links=hand_links(description.joints),
    )
    if overrides.kernel_knobs:
        try:
            posture = KernelPosture.model_validate(
                {**posture.model_dump(), **overrides.kernel_knobs}
            )
        except ValidationError as exc:  # per-field values were checked; belt and braces
            return None, [diag("OR408", f"kernel override: {exc.errors()[0]['msg']}", path=path)]
    found = [
        diag(
            "OR404",
            f"this would make the kernel weaker than the baseline: {problem}",
            path=path,
            hint="a --set on safety_kernel may only tighten robot.yaml's safety block: lower "
            "max_joint_speed_factor or world_voxel_deadline_s, raise world_voxel_margin_m",
        )
        for problem in baseline_violations(posture, description.safety)
    ]
    return (None if found else posture), found
