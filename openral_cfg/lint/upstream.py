"""Rules for what the upstream OpenRAL format can say and format 1 cannot: declared fields
of view, capabilities, base kinematics, grippers, footprints, assets.

Each rule returns [] for a format-1 file (``ctx.upstream is None``) unless it says
otherwise. Findings land on the upstream key that is wrong (``ctx.report_source``).
"""

from __future__ import annotations

import math
import re

from openral_cfg.diagnostics import Diagnostic
from openral_cfg.lint.context import LintInput
from openral_cfg.lint.kinematics import tree_order

FOV_TOLERANCE = 0.01  # 1 %, as for the MJCF fovy (OR307)
CAMERA_MODALITIES = frozenset({"rgb", "depth", "stereo", "ir"})
LIDAR_MODALITIES = frozenset({"lidar_2d", "point_cloud"})
VERTICAL_COS = math.cos(math.radians(1.0))
FORWARD = re.compile(r"(^|_)(x|forward|fwd)($|_)")
SIDE = re.compile(r"(^|_)(y|side|lateral|strafe)($|_)")
URDF_POSITION_M = 1e-3  # the MJCF check's tolerances (OR313)
URDF_ANGLE_DEG = 0.1
URDF_LIMIT_SLACK = 1e-6
RANDOM_CONFIGURATIONS = 5
SEED = 0


# --- two sensors, one camera (both formats) -------------------------------------------


def camera_pose_aliased(ctx: LintInput) -> list[Diagnostic]:
    """OR330: two sensors rendering from one MJCF camera under different frame ids
    publish one pose under two names; a detection stamped with one frame is then lifted
    with the other's intrinsics (the seed's mis-stamped detections)."""
    if ctx.upstream is not None:
        # Upstream: depth sensors name their camera in metadata.mjcf_camera, RGB cameras
        # by sim_camera_name, and an RGB camera naming neither renders from the MJCF
        # camera of its own name.
        named = [
            (i, s.name, s.frame_id, s.mjcf_camera or (s.name if s.modality == "rgb" else None),
             ("sensors", i, "metadata", "mjcf_camera") if s.metadata.mjcf_camera
             else ("sensors", i, "sim_camera_name") if s.sim_camera_name
             else ("sensors", i, "name"))
            for i, s in enumerate(ctx.upstream.sensors)
        ]
        report = ctx.report_source
    else:
        named = [
            (i, s.name, s.frame_id, s.metadata.mjcf_camera,
             ("sensors", i, "metadata", "mjcf_camera"))
            for i, s in enumerate(ctx.description.sensors)
        ]
        report = ctx.report
    first: dict[str, tuple[str, str]] = {}
    out = []
    for _, name, frame, camera, key in named:
        if camera is None:
            continue
        seen = first.setdefault(camera, (name, frame))
        if seen[1] != frame:
            out.append(
                report(
                    "OR330",
                    f"sensor '{name}' renders from MJCF camera '{camera}' like sensor "
                    f"'{seen[0]}', but under frame '{frame}' instead of '{seen[1]}'",
                    key,
                    f"give each sensor its own camera, or frame both as '{seen[1]}'",
                )
            )
    return out


# --- intrinsics against the file's own field of view -----------------------------------


def intrinsics_fov_mismatch(ctx: LintInput) -> list[Diagnostic]:
    """OR331: f = (size/2)/tan(fov/2). A declared fov that disagrees with the focal
    length in the same file means one of them is wrong, and the lifter trusts fx/fy."""
    if ctx.upstream is None:
        return []
    out = []
    for i, s in enumerate(ctx.upstream.sensors):
        k = s.intrinsics
        if k is None or k.width <= 0 or k.height <= 0:
            continue
        declared: list[tuple[str, float, tuple[str | int, ...]]] = []
        if s.sim_placement is not None and s.sim_placement.fovy_deg is not None:
            declared.append(("fy", s.sim_placement.fovy_deg,
                             ("sensors", i, "sim_placement", "fovy_deg")))
        if s.fov_v_deg is not None:
            declared.append(("fy", s.fov_v_deg, ("sensors", i, "fov_v_deg")))
        if s.fov_h_deg is not None:
            declared.append(("fx", s.fov_h_deg, ("sensors", i, "fov_h_deg")))
        for field, fov, where in declared:
            if not 0 < fov < 180:
                continue
            size = k.height if field == "fy" else k.width
            value = k.fy if field == "fy" else k.fx
            expected = (size / 2.0) / math.tan(math.radians(fov) / 2.0)
            off = abs(value - expected) / expected
            if off > FOV_TOLERANCE:
                line = ctx.source_line(where)
                out.append(
                    ctx.report_source(
                        "OR331",
                        f"sensor '{s.name}' {field}={value:g} but {where[-1]}={fov:g}° "
                        f"(line {line}) with {'height' if field == 'fy' else 'width'} "
                        f"{size} gives {expected:.2f} ({off:.1%} off)",
                        ("sensors", i, "intrinsics", field),
                        f"set {field}: {expected:.2f}, or correct {where[-1]}",
                    )
                )
    return out


# --- capabilities against the description ---------------------------------------------


def capability_contradiction(ctx: LintInput) -> list[Diagnostic]:
    """OR332: capability flags drive which skills a robot is offered; a flag the
    sensors or arms contradict offers the wrong ones."""
    robot = ctx.upstream
    if robot is None:
        return []
    caps = robot.capabilities
    out = []
    cameras = [s.name for s in robot.sensors if s.modality in CAMERA_MODALITIES]
    lidars = [s.name for s in robot.sensors if s.modality in LIDAR_MODALITIES]
    key = ("capabilities",)
    if not caps.has_vision and cameras:
        out.append(ctx.report_source(
            "OR332", f"capabilities.has_vision is false, but the robot declares cameras "
            f"{cameras}", (*key, "has_vision"), "set has_vision: true"))
    if caps.has_lidar and not lidars:
        out.append(ctx.report_source(
            "OR332", "capabilities.has_lidar is true, but no lidar_2d or point_cloud sensor "
            "is declared", (*key, "has_lidar"), "declare the lidar, or set has_lidar: false"))
    if not caps.has_lidar and lidars:
        out.append(ctx.report_source(
            "OR332", f"capabilities.has_lidar is false, but the robot declares {lidars}",
            (*key, "has_lidar"), "set has_lidar: true"))
    arms = _arm_chains(ctx)
    if caps.bimanual and arms < 2:
        out.append(ctx.report_source(
            "OR332", f"capabilities.bimanual is true, but joints[] hold {arms} arm chain(s) "
            "(joints with role arm)", (*key, "bimanual"),
            "set bimanual: false, or give both arms' joints role: arm"))
    if not caps.bimanual and (arms >= 2 or robot.embodiment_kind == "bimanual"):
        out.append(ctx.report_source(
            "OR332", f"capabilities.bimanual is false, but the robot is "
            f"{'embodiment_kind bimanual' if arms < 2 else f'{arms} arm chains'}",
            (*key, "bimanual"), "set bimanual: true"))
    return out


def _arm_chains(ctx: LintInput) -> int:
    """Arm chains = role-arm joints reachable from base_frame whose parent is not the
    child of another arm joint (an unreachable joint is OR320's, not a second arm)."""
    joints = ctx.description.joints
    reached = set(tree_order(joints, ctx.description.base_frame))
    arm = [j for i, j in enumerate(joints) if j.role == "arm" and i in reached]
    children = {j.child_link for j in arm}
    return sum(1 for j in arm if j.parent_link not in children)


# --- base kinematics --------------------------------------------------------------------


def base_axis_vertical(ctx: LintInput) -> list[Diagnostic]:
    """OR333: a planar base's forward and side joints translate in the floor plane; left
    on the default axis (0, 0, 1) they would lift the robot instead. Forward/side is read
    from the position in base_joints ([forward, side, yaw]) or from the joint's (or its
    MJCF joint's) name. Both formats."""
    robot = ctx.upstream
    joints: list[tuple[int, str, str, str, tuple[float, float, float], str | None]] = []
    if robot is not None:
        joints = [(i, j.name, j.role, j.joint_type, j.axis_xyz, j.sim_joint_name)
                  for i, j in enumerate(robot.joints)]
        order = list(robot.base_joints or ())
        report = ctx.report_source
    else:
        joints = [(i, j.name, j.role, j.joint_type, j.axis_xyz, j.sim_joint_name)
                  for i, j in enumerate(ctx.description.joints)]
        order = []
        report = ctx.report
    out = []
    for i, name, role, jtype, axis, sim_name in joints:
        if role != "base" or jtype != "prismatic":
            continue
        norm = math.sqrt(sum(a * a for a in axis))
        if norm == 0 or abs(axis[2]) / norm < VERTICAL_COS:
            continue
        words = " ".join(n.lower() for n in (name, sim_name or ""))
        if name in order[:1] or FORWARD.search(words):
            meant, want = "forward", "[1, 0, 0]"
        elif name in order[1:2] or SIDE.search(words):
            meant, want = "side", "[0, 1, 0]"
        else:
            continue
        out.append(report(
            "OR333",
            f"base joint '{name}' is the base's {meant} axis but translates along "
            f"{list(axis)} (vertically)"
            + ("; axis_xyz is not set and defaults to [0, 0, 1]" if _unset(ctx, i) else ""),
            ("joints", i, "axis_xyz"),
            f"set axis_xyz: {want}",
        ))
    return out


def _unset(ctx: LintInput, i: int) -> bool:
    src = ctx.source if ctx.source is not None else ctx.doc
    return ("joints", i, "axis_xyz") not in src.positions


def base_yaw_limited(ctx: LintInput) -> list[Diagnostic]:
    """OR334: a wheeled base turns without end stops; finite yaw limits make the kernel
    refuse a turn past ±limit that the base can make (and unwrap the angle wrongly)."""
    robot = ctx.upstream
    if robot is None or robot.base_kinematics is None:
        return []
    out = []
    for i, j in enumerate(robot.joints):
        if j.role != "base" or j.joint_type != "revolute" or j.position_limits is None:
            continue
        norm = math.sqrt(sum(a * a for a in j.axis_xyz))
        if norm == 0 or abs(j.axis_xyz[2]) / norm < VERTICAL_COS:
            continue
        lo, hi = j.position_limits
        out.append(ctx.report_source(
            "OR334",
            f"base yaw joint '{j.name}' is limited to [{lo:g}, {hi:g}] but a "
            f"{robot.base_kinematics} base rotates freely",
            ("joints", i, "position_limits"),
            "make it joint_type: continuous (no position limits)",
        ))
    return out


# --- grippers ---------------------------------------------------------------------------


def gripper_limits_contradict(ctx: LintInput) -> list[Diagnostic]:
    """OR335: the HAL maps a gripper command through sim.grippers: a normalised write
    takes [0, 1] (0 closed), a passthrough write takes ctrl_range itself. position_limits
    outside that range are commands the gripper cannot take."""
    robot = ctx.upstream
    if robot is None or robot.sim is None:
        return []
    index = {j.name: i for i, j in enumerate(robot.joints)}
    out = []
    for g_i, g in enumerate(robot.sim.grippers):
        lo_c, hi_c = g.ctrl_range
        if not lo_c < hi_c:
            out.append(ctx.report_source(
                "OR335", f"sim.grippers[{g_i}] ctrl_range [{lo_c:g}, {hi_c:g}] is empty or "
                "reversed", ("sim", "grippers", g_i, "ctrl_range"), "write [low, high]"))
            continue
        i = index.get(g.joint)
        limits = robot.joints[i].position_limits if i is not None else None
        if limits is None:
            continue
        lo, hi = (0.0, 1.0) if g.write_mode == "normalised" else (lo_c, hi_c)
        if limits[0] < lo - 1e-9 or limits[1] > hi + 1e-9 or not limits[0] < limits[1]:
            what = ("a normalised command in [0, 1] (0 = closed)" if g.write_mode == "normalised"
                    else f"the raw ctrl_range [{lo_c:g}, {hi_c:g}]")
            line = ctx.source_line(("sim", "grippers", g_i))
            out.append(ctx.report_source(
                "OR335",
                f"gripper joint '{g.joint}' position_limits [{limits[0]:g}, {limits[1]:g}] "
                f"but sim.grippers (line {line}, write_mode {g.write_mode}) takes {what}",
                ("joints", i, "position_limits"),
                f"set position_limits: [{lo:g}, {hi:g}]",
            ))
    return out


# --- footprint, name --------------------------------------------------------------------


def footprint_radius_too_small(ctx: LintInput) -> list[Diagnostic]:
    """OR336: Nav2 plans with robot_radius = footprint_radius; a circle that does not
    contain the footprint polygon lets the corners hit what the planner thinks is clear."""
    robot = ctx.upstream
    if robot is None or robot.footprint_radius is None or not robot.footprint_polygon:
        return []
    need = max(math.hypot(x, y) for x, y in robot.footprint_polygon)
    if robot.footprint_radius >= need - 1e-9:
        return []
    return [ctx.report_source(
        "OR336",
        f"footprint_radius {robot.footprint_radius:g} m is smaller than the footprint "
        f"polygon's circumscribed radius {need:.4f} m",
        ("footprint_radius",),
        f"set footprint_radius: {math.ceil(need * 1000) / 1000:g} (or more)",
    )]


def name_folder_mismatch(ctx: LintInput) -> list[Diagnostic]:
    """OR337: upstream finds a robot by its folder and names it by ``name``; two
    different names make `--robot NAME` and the robot's identity disagree."""
    robot = ctx.upstream
    if robot is None:
        return []
    folder = ctx.doc.path.parent.name
    if not folder or robot.name == folder:
        return []
    return [ctx.report_source(
        "OR337", f"name '{robot.name}' differs from its folder '{folder}'", ("name",),
        f"rename the folder or set name: {folder}")]


# --- assets -----------------------------------------------------------------------------

_CHECKS = {
    "urdf": "URDF checks (joint names, links, origins, axes, limits, FK; SRDF links)",
    "mjcf": "MJCF checks (cameras, joints, FK: OR306, OR309, OR313)",
    "srdf": "SRDF checks (disable_collisions against allowed_collision_pairs)",
}


def asset_ref_offline(ctx: LintInput) -> list[Diagnostic]:
    """OR338: rd:, menagerie:, gym_aloha:, openarm: need packages this tool does not
    fetch (it never goes to the network); say which checks therefore did not run."""
    if ctx.assets is None:
        return []
    keys = {"urdf": ("assets", "urdf", "ref"), "mjcf": ("assets", "mjcf"),
            "srdf": ("assets", "srdf")}
    return [
        ctx.report_source(
            "OR338", f"assets.{kind} '{ref}' cannot be resolved offline: {_CHECKS[kind]} "
            "did not run", keys[kind],
            "vendor the file next to robot.yaml and reference it as file:<name> to check it")
        for kind, ref in ctx.assets.offline
    ]


def root_frame_unused(ctx: LintInput) -> list[Diagnostic]:
    """OR342: upstream's launch publishes base_frame -> root_frame and the URDF's chain
    hangs off root_frame. When no joint in joints[] starts at root_frame, joints[] roots
    the arm elsewhere: the kernel's FK and the published TF describe two different trees
    (e.g. joint1's origin counted from base_frame here and from root_frame in the URDF)."""
    robot = ctx.upstream
    urdf = robot.assets.urdf if robot is not None else None
    if robot is None or urdf is None or urdf.root_frame in (None, robot.base_frame):
        return []
    if any(j.parent_link == urdf.root_frame for j in robot.joints):
        return []
    direct = [j.name for j in robot.joints if j.parent_link == robot.base_frame
              and j.role != "base"]
    return [ctx.report_source(
        "OR342",
        f"assets.urdf.root_frame '{urdf.root_frame}' is the parent of no joint; "
        + (f"{direct} start at base_frame '{robot.base_frame}' instead"
           if direct else "nothing hangs off it"),
        ("assets", "urdf", "root_frame"),
        f"root the first arm joint at '{urdf.root_frame}' with the URDF's origin, or drop "
        "root_frame",
    )]


def srdf_mismatch(ctx: LintInput) -> list[Diagnostic]:
    """OR341: allowed_collision_pairs are lowered from the SRDF's disable_collisions; a
    pair the SRDF does not disable is one the kernel skips but MoveIt checks. SRDF links
    the URDF lacks mean the two files describe different robots."""
    if ctx.assets is None or ctx.assets.srdf is None or ctx.upstream is None:
        return []
    srdf = ctx.assets.srdf
    disabled = {frozenset(p) for p in srdf.disabled}
    # Through the one prefix/suffix OR346 reports (the SRDF names the URDF's links).
    mapping = None
    if ctx.assets.urdf is not None:
        from openral_cfg.lint.urdf_check import name_mapping

        mapping = name_mapping(ctx.upstream, ctx.assets.urdf)
    m = mapping if mapping is not None else str
    out = []
    for i, (a, b) in enumerate(ctx.upstream.allowed_collision_pairs):
        if frozenset((m(a), m(b))) not in disabled:
            out.append(ctx.report_source(
                "OR341",
                f"allowed collision pair [{a}, {b}] is not disabled in the SRDF: the kernel "
                "would skip a pair the SRDF says can collide",
                ("allowed_collision_pairs", i),
                "regenerate allowed_collision_pairs from the SRDF, or add the pair there",
            ))
    urdf = ctx.assets.urdf
    if urdf is not None:
        unknown = sorted(srdf.links - urdf.links)
        if unknown:
            out.append(ctx.report_source(
                "OR341", f"the SRDF names links the URDF does not have: {unknown}",
                ("assets", "srdf"), "the SRDF and the URDF must describe the same robot"))
    return out


def urdf_mismatch(ctx: LintInput) -> list[Diagnostic]:
    """OR340 (and OR344, OR345, OR346): joints[] against a file: URDF, by forward
    kinematics of every joint frame with fixed joints folded, numbers at the precision
    files print, one finding for a consistent name mapping (lint/urdf_check.py)."""
    robot = ctx.upstream
    if robot is None or ctx.assets is None or ctx.assets.urdf is None:
        return []
    from openral_cfg.lint import urdf_check

    return urdf_check.check(ctx, robot, ctx.assets.urdf)
