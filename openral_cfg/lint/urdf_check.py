"""OR340 and its three companions: an upstream robot's joints[] against its file: URDF,
compared the way the two files mean the robot, not row by row.

- **Names.** A consistent prefix or suffix on the names of one file (a xacro
  ``prefix:=left_`` on one side only) is one cause: one OR346 warning listing the pairs,
  and the rest of the check runs through the mapping.
- **The chain.** Every joint's frame (``T_parent_link · origin``) is posed at q = 0 and
  expressed relative to its *anchor*: the child link of the nearest movable joint above
  it (or base_frame). Fixed joints between two movable joints therefore fold: a
  robot.yaml that merges the URDF's fixed ``base_link -> base_link_inertia`` (yaw π) into
  ``shoulder_pan_joint``'s origin and names ``base_link`` as its parent poses the same
  frame, and gets one OR345 info saying so. Between two anchors nothing moves, so the
  relative frame, the joint type and the axis (expressed in the anchor's frame) fix the
  forward kinematics at every configuration; and since each joint is compared against
  its own anchor, one wrong origin is one error, not one per link below it.
- **Numbers** are equal when they agree at the precision files print them: within
  1 mrad (angles, rad/s), 0.1 mm (lengths, m/s) or 0.05 % of the value, whichever is
  looser. 2.88 vs 2.8798 and 3.142 vs 3.14159 are the same numbers.
- **Limits** may be tighter than the URDF's (conservative). Looser by more than the print
  precision is an OR340 error, except within JUDGE_FRACTION (15 %) of the URDF's value
  (velocity, effort) or of its half-range (position limits): an OR344 warning, since a
  datasheet figure against a derated or rounded URDF (10 vs 9 rad/s, ±2.09 vs ±2 rad)
  needs a person to say which file is right. The kernel enforces robot.yaml's value
  either way; ``lint --strict`` makes the warning fail.
- **Frames and axes** off by more than print precision are OR340, except within the MJCF
  check's tolerance (OR313: 1 mm / 0.1°), where they are OR344 too: 3.14 for π in an
  rpy (1.6 mrad) is beyond 0.05 % but not a different robot.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from openral_cfg.description.assets import UrdfFacts, UrdfJoint
from openral_cfg.description.upstream import UJoint, UpstreamRobot
from openral_cfg.diagnostics import Diagnostic
from openral_cfg.lint.context import LintInput

if TYPE_CHECKING:
    import numpy as np

ANGLE_TOL = 1e-3  # rad (and rad/s): 1 mrad
LENGTH_TOL = 1e-4  # m (and m/s): 0.1 mm
RELATIVE_TOL = 5e-4  # 0.05 % of the value
JUDGE_FRACTION = 0.15  # looser by at most this much: a warning (OR344), beyond: OR340
# Frames and axes off by more than print precision but within the MJCF check's tolerance
# (OR313: 1 mm / 0.1°, below what the kernel's capsules resolve): OR344, beyond: OR340.
JUDGE_POSITION_M = 1e-3
JUDGE_ANGLE_RAD = math.radians(0.1)
MOVABLE = ("revolute", "continuous", "prismatic")


def same_number(a: float, b: float, absolute: float) -> bool:
    """Equal at the precision files print: within ``absolute`` or 0.05 %, the looser."""
    return abs(a - b) <= max(absolute, RELATIVE_TOL * max(abs(a), abs(b)))


# --- a consistent name mapping ----------------------------------------------------------


@dataclass(frozen=True)
class NameMap:
    """robot.yaml name -> URDF name, for the names one prefix or suffix explains."""

    kind: Literal["prefix", "suffix"]
    affix: str
    side: Literal["robot.yaml", "URDF"]  # the file whose names carry the affix
    pairs: tuple[tuple[str, str], ...]

    def __call__(self, name: str) -> str:
        return dict(self.pairs).get(name, name)


def _mapped(name: str, kind: str, side: str, affix: str, known: frozenset[str]) -> str | None:
    if name in known:
        return None
    if side == "robot.yaml":
        if kind == "prefix" and name.startswith(affix):
            cand = name[len(affix):]
        elif kind == "suffix" and name.endswith(affix):
            cand = name[: -len(affix)]
        else:
            return None
    else:
        cand = affix + name if kind == "prefix" else name + affix
    return cand if cand in known else None


def find_mapping(evidence: list[str], everything: list[str],
                 known: frozenset[str]) -> NameMap | None:
    """The one prefix or suffix that explains the most names of ``evidence`` the URDF
    lacks: at least two of them and at least half. Applied to ``everything``."""
    unmatched = [n for n in dict.fromkeys(evidence) if n not in known]
    if len(unmatched) < 2:
        return None
    votes: dict[tuple[str, str, str], set[str]] = {}
    for n in unmatched:
        for u in sorted(known):
            if len(n) > len(u):
                if n.endswith(u):
                    votes.setdefault(("prefix", "robot.yaml", n[: -len(u)]), set()).add(n)
                if n.startswith(u):
                    votes.setdefault(("suffix", "robot.yaml", n[len(u):]), set()).add(n)
            elif len(u) > len(n):
                if u.endswith(n):
                    votes.setdefault(("prefix", "URDF", u[: -len(n)]), set()).add(n)
                if u.startswith(n):
                    votes.setdefault(("suffix", "URDF", u[len(n):]), set()).add(n)
    if not votes:
        return None
    # Most names explained; then the longer affix ('left_' over '_'); then a stable order.
    most = max(len(v) for v in votes.values())
    top = sorted((k for k, v in votes.items() if len(v) == most), key=lambda k: (-len(k[2]), k))
    kind, side, affix = top[0]
    names = votes[top[0]]
    # Two different affixes explaining as many names (left_ and right_ of a bimanual URDF)
    # is no consistent mapping; 'ur_' over '_' (one inside the other) is.
    if any(k[2] not in affix for k in top[1:]):
        return None
    if len(names) < 2 or 2 * len(names) < len(unmatched):
        return None
    pairs = []
    for n in dict.fromkeys(everything):
        m = _mapped(n, kind, side, affix, known)
        if m is not None:
            pairs.append((n, m))
    return NameMap(kind, affix, side, tuple(pairs))  # type: ignore[arg-type]


# --- a tree of joint frames at q = 0 ----------------------------------------------------


@dataclass(frozen=True)
class _Edge:
    name: str
    joint_type: str
    parent: str
    child: str
    origin: np.ndarray


class _Chain:
    """Link poses at q = 0 from ``root`` (walking parent -> child only), and each link's
    anchor: the link itself when a movable joint produces it, else its parent's anchor;
    None stands for the root."""

    def __init__(self, edges: list[_Edge], root: str) -> None:
        import numpy as np

        children: dict[str, list[_Edge]] = {}
        seen: set[str] = set()
        for e in edges:
            if e.child in seen:  # a second parent (OR303): keep the first
                continue
            seen.add(e.child)
            children.setdefault(e.parent, []).append(e)
        self.root = root
        self.pose: dict[str, np.ndarray] = {root: np.eye(4)}
        self.anchor: dict[str, str | None] = {root: None}
        self.up: dict[str, _Edge] = {}
        stack = [root]
        while stack:
            link = stack.pop()
            for e in children.get(link, ()):
                if e.child in self.pose:  # a cycle
                    continue
                self.pose[e.child] = self.pose[link] @ e.origin
                self.anchor[e.child] = e.child if e.joint_type in MOVABLE \
                    else self.anchor[link]
                self.up[e.child] = e
                stack.append(e.child)

    def relative(self, parent: str, origin: np.ndarray) -> np.ndarray:
        """The frame ``pose[parent] · origin`` relative to ``parent``'s anchor."""
        anchor = self.anchor[parent]
        frame = self.pose[parent] @ origin
        return frame if anchor is None else _rigid_inverse(self.pose[anchor]) @ frame

    def fixed_path(self, a: str, b: str) -> list[str]:
        """Joint names between links a and b (one above the other, or siblings)."""
        def up(link: str) -> list[str]:
            path = [link]
            while path[-1] in self.up:
                path.append(self.up[path[-1]].parent)
            return path

        pa, pb = up(a), up(b)
        common = next((x for x in pa if x in pb), None)
        if common is None:
            return []
        names = [self.up[x].name for x in pa[: pa.index(common)]]
        names += [self.up[x].name for x in pb[: pb.index(common)]]
        return names


def _rigid_inverse(t: np.ndarray) -> np.ndarray:
    out = t.copy()
    out[:3, :3] = t[:3, :3].T
    out[:3, 3] = -(t[:3, :3].T @ t[:3, 3])
    return out


def _transform(xyz: tuple[float, ...], rpy: tuple[float, ...]) -> np.ndarray:
    from openral_cfg.geometry import make_transform, rpy_to_matrix

    return make_transform(rpy_to_matrix(rpy), xyz)


def _angle(r: np.ndarray) -> float:
    """Rotation angle (rad) of a 3x3 rotation matrix, accurate near zero."""
    s = math.sqrt(float(r[2, 1] - r[1, 2]) ** 2 + float(r[0, 2] - r[2, 0]) ** 2
                  + float(r[1, 0] - r[0, 1]) ** 2) / 2.0
    c = (float(r[0, 0] + r[1, 1] + r[2, 2]) - 1.0) / 2.0
    return math.atan2(s, c)


def _rpy(r: np.ndarray) -> tuple[float, float, float]:
    """URDF rpy (R = Rz(yaw) Ry(pitch) Rx(roll)) of a rotation matrix."""
    pitch = math.asin(max(-1.0, min(1.0, -float(r[2, 0]))))
    if abs(math.cos(pitch)) > 1e-9:
        return (math.atan2(r[2, 1], r[2, 2]), pitch, math.atan2(r[1, 0], r[0, 0]))
    return (0.0, pitch, math.atan2(-r[0, 1], r[1, 1]))


def _fmt(values: tuple[float, ...] | list[float], digits: int = 6) -> str:
    """Numbers as a robot.yaml would print them (rounded below print precision)."""
    return "[" + ", ".join(f"{round(v, digits) + 0.0:g}" for v in values) + "]"


# --- the check --------------------------------------------------------------------------


def name_mapping(robot: UpstreamRobot, urdf: UrdfFacts) -> NameMap | None:
    """The consistent prefix/suffix between joints[] (with base_frame) and the URDF, if
    any. OR341 maps allowed_collision_pairs through it too: the SRDF names the URDF's
    links, so one prefix must not become one warning per pair there either."""
    known = frozenset(urdf.links | {u.name for u in urdf.joints})
    mount = robot.assets.urdf
    root_frame = mount.root_frame if mount is not None else None
    evidence = [robot.base_frame]
    everything = [robot.base_frame] + ([root_frame] if root_frame else [])
    for j in robot.joints:
        if j.role == "base":
            continue
        if j.role != "gripper":
            evidence += [j.name, j.child_link]
        evidence.append(j.parent_link)
        everything += [j.name, j.parent_link, j.child_link]
    return find_mapping(evidence, everything, known)


def check(ctx: LintInput, robot: UpstreamRobot, urdf: UrdfFacts) -> list[Diagnostic]:
    out: list[Diagnostic] = []
    joints = [(i, j) for i, j in enumerate(robot.joints) if j.role != "base"]
    mount = robot.assets.urdf
    root_frame = mount.root_frame if mount is not None else None
    mapping = name_mapping(robot, urdf)
    m: Callable[[str], str] = mapping if mapping is not None else str
    if mapping is not None:
        out.append(_mapping_finding(ctx, robot, mapping))

    base = m(robot.base_frame)
    root = m(root_frame) if root_frame else None
    offset = (mount.base_to_root_xyz_rpy if mount is not None and mount.base_to_root_xyz_rpy
              else (0.0,) * 6)
    mount_edge = None
    if root is not None and root != base:
        mount_edge = _Edge(f"{base} -> {root} (base_to_root_xyz_rpy)", "fixed", base, root,
                           _transform(offset[:3], offset[3:]))
    theirs = [_Edge(u.name, u.joint_type, u.parent, u.child, u.origin) for u in urdf.joints]
    has_parent = {u.child for u in urdf.joints}
    if mount_edge is not None and root not in has_parent:
        theirs.append(mount_edge)
    mine = [_Edge(m(j.name), j.joint_type, m(j.parent_link), m(j.child_link),
                  _transform(j.origin_xyz, j.origin_rpy)) for _, j in joints]
    if mount_edge is not None:
        mine.append(mount_edge)
    # The URDF is posed from base_frame when it has it (or the mount reaches it); else
    # its root link stands for base_frame (both are then the root anchor, None).
    their_root = base if base in {e.child for e in theirs} | {e.parent for e in theirs} \
        else (urdf.root or base)
    y_chain, u_chain = _Chain(mine, base), _Chain(theirs, their_root)
    by_name = {u.name: u for u in urdf.joints}
    by_child = {u.child: u for u in urdf.joints}

    for i, j in joints:
        u = by_name.get(m(j.name))
        synthetic = False
        if u is None and j.role == "gripper":
            # A width channel over two fingers is not a URDF joint by design; when its
            # child link is the URDF's, its frame still has to be the URDF's.
            u = by_child.get(m(j.child_link))
            synthetic = u is not None
        if u is None:
            if j.role != "gripper":
                out.append(ctx.report_source(
                    "OR340", f"joint '{j.name}' is not a joint of the URDF",
                    ("joints", i, "name"), _closest_hint(m(j.name), urdf)))
            continue
        out.extend(_one_joint(ctx, i, j, u, m, (y_chain, u_chain), synthetic))
    return out


def _one_joint(ctx: LintInput, i: int, j: UJoint, u: UrdfJoint, m: Callable[[str], str],
               chains: tuple[_Chain, _Chain], synthetic: bool) -> list[Diagnostic]:
    import numpy as np

    y_chain, u_chain = chains
    out: list[Diagnostic] = []
    if not synthetic and j.joint_type != u.joint_type:
        return [ctx.report_source(
            "OR340", f"joint '{j.name}' joint_type '{j.joint_type}' but the URDF says "
            f"'{u.joint_type}'", ("joints", i, "joint_type"), f"set joint_type: {u.joint_type}")]
    if m(j.child_link) != u.child:
        return [ctx.report_source(
            "OR340", f"joint '{j.name}' child_link '{j.child_link}' but the URDF says "
            f"'{u.child}'", ("joints", i, "child_link"), f"set child_link: {u.child}")]
    parent = m(j.parent_link)
    origin = _transform(j.origin_xyz, j.origin_rpy)
    posed = parent in y_chain.pose and u.parent in u_chain.pose
    # A parent the URDF's tree lacks (its links and the base_frame -> root_frame mount)
    # is no fold: the TF published from the URDF never has that link.
    if parent != u.parent and (not posed or parent not in u_chain.pose):
        return [ctx.report_source(
            "OR340", f"joint '{j.name}' parent_link '{j.parent_link}' but the URDF says "
            f"'{u.parent}'", ("joints", i, "parent_link"), f"set parent_link: {u.parent}")]
    if posed:
        a_mine, a_theirs = y_chain.anchor[parent], u_chain.anchor[u.parent]
        if a_mine != a_theirs:
            def after(a: str | None) -> str:
                return f"after the joint producing '{a}'" if a else "directly on base_frame"

            return [ctx.report_source(
                "OR340", f"joint '{j.name}' hangs {after(a_mine)} here but {after(a_theirs)} "
                f"in the URDF (parent '{u.parent}')", ("joints", i, "parent_link"),
                f"set parent_link: {u.parent} with the URDF joint's origin")]
        rel_mine = y_chain.relative(parent, origin)
        rel_theirs = u_chain.relative(u.parent, u.origin)
    else:  # neither side reaches this joint from base_frame: compare the rows
        rel_mine, rel_theirs = origin, u.origin
    dist = float(np.linalg.norm(rel_mine[:3, 3] - rel_theirs[:3, 3]))
    angle = _angle(rel_mine[:3, :3].T @ rel_theirs[:3, :3])
    pos_tol = max(LENGTH_TOL, RELATIVE_TOL * float(np.linalg.norm(rel_theirs[:3, 3])))
    ang_tol = max(ANGLE_TOL, RELATIVE_TOL * _angle(rel_theirs[:3, :3]))
    folded = posed and parent != u.parent
    frame_ok = dist <= pos_tol and angle <= ang_tol
    if not frame_ok:
        # The origin that would pose the URDF's frame from this parent link.
        if posed:
            a = y_chain.anchor[parent]
            base = y_chain.pose[a] if a is not None else np.eye(4)
            need = np.linalg.inv(y_chain.pose[parent]) @ base @ rel_theirs
        else:
            need = u.origin
        xyz, rpy = [float(v) for v in need[:3, 3]], list(_rpy(need[:3, :3]))
        field = "origin_xyz" if dist > pos_tol else "origin_rpy"
        src = ctx.source if ctx.source is not None else ctx.doc
        key: tuple[str | int, ...] = ("joints", i, field)
        if key not in src.positions:
            key = ("joints", i, "origin_xyz") if ("joints", i, "origin_xyz") in src.positions \
                else ("joints", i)
        note = (f"; parent_link '{j.parent_link}' where the URDF says '{u.parent}'"
                if parent != u.parent else "")
        anchor = (y_chain.anchor[parent] or y_chain.root) if posed else j.parent_link
        small = dist <= JUDGE_POSITION_M and angle <= JUDGE_ANGLE_RAD
        out.append(ctx.report_source(
            "OR344" if small else "OR340",
            f"joint '{j.name}' frame is {dist * 1000:.2f} mm / {angle * 1000:.2f} mrad "
            f"from the URDF's, posed from '{anchor}' at q = 0{note}"
            + (" (more than print precision, within 1 mm / 0.1°)" if small else ""), key,
            f"from parent_link '{j.parent_link}' the URDF's frame is origin_xyz: {_fmt(xyz)}, "
            f"origin_rpy: {_fmt(rpy)}"))
    elif folded:
        path = u_chain.fixed_path(parent, u.parent)
        folds = (f"fixed joint '{path[0]}' is" if len(path) == 1
                 else f"fixed joints {path} are")
        out.append(ctx.report_source(
            "OR345", f"joint '{j.name}' names parent_link '{j.parent_link}' where the URDF says "
            f"'{u.parent}': the URDF's {folds} folded into its origin, and "
            f"its frame agrees by forward kinematics ({dist * 1000:.2f} mm / "
            f"{angle * 1000:.2f} mrad)", ("joints", i, "parent_link"),
            "nothing to do: the chain is the same; the URDF's TF also publishes "
            f"'{u.parent}'"))
    if synthetic or j.joint_type not in MOVABLE:
        return out
    axis_mine = np.asarray(j.axis_xyz, float)
    axis_theirs = np.asarray(u.axis, float)
    if np.linalg.norm(axis_mine) > 0 and np.linalg.norm(axis_theirs) > 0:
        axis_mine = axis_mine / np.linalg.norm(axis_mine)
        axis_theirs = axis_theirs / np.linalg.norm(axis_theirs)
        in_anchor = _between(rel_mine[:3, :3] @ axis_mine, rel_theirs[:3, :3] @ axis_theirs)
        local = _between(axis_mine, axis_theirs)
        # A frame already reported as rotated with the axis left as written is one cause.
        if in_anchor > ANGLE_TOL and (frame_ok or local > ANGLE_TOL):
            want = rel_mine[:3, :3].T @ rel_theirs[:3, :3] @ axis_theirs
            out.append(ctx.report_source(
                "OR344" if in_anchor <= JUDGE_ANGLE_RAD else "OR340",
                f"joint '{j.name}' axis_xyz {_fmt(list(j.axis_xyz))} is "
                f"{in_anchor * 1000:.0f} mrad ({math.degrees(in_anchor):.1f}°) from the URDF's "
                f"axis {_fmt(list(u.axis))}", ("joints", i, "axis_xyz"),
                f"set axis_xyz: {_fmt([float(v) for v in want], 4)}"))
    out.extend(_limits(ctx, i, j, u))
    return out


def _between(a: np.ndarray, b: np.ndarray) -> float:
    """Angle (rad) between two unit vectors, accurate near zero."""
    ax, ay, az = (float(v) for v in a)
    bx, by, bz = (float(v) for v in b)
    cross = math.sqrt((ay * bz - az * by) ** 2 + (az * bx - ax * bz) ** 2
                      + (ax * by - ay * bx) ** 2)
    return math.atan2(cross, ax * bx + ay * by + az * bz)


def _limits(ctx: LintInput, i: int, j: UJoint, u: UrdfJoint) -> list[Diagnostic]:
    rotary = j.joint_type in ("revolute", "continuous")
    absolute = ANGLE_TOL if rotary else LENGTH_TOL
    unit, speed = ("rad", "rad/s") if rotary else ("m", "m/s")
    out = []
    if j.position_limits is not None and u.lower is not None and u.upper is not None \
            and j.joint_type in ("revolute", "prismatic"):
        lo, hi = j.position_limits
        half = (u.upper - u.lower) / 2.0
        worse = max(_looser(u.lower, lo, -1, absolute, half),
                    _looser(u.upper, hi, 1, absolute, half), key=_rank)
        if worse is not None:
            out.append(_limit_finding(
                ctx, worse, j.name, "position_limits", f"[{lo:g}, {hi:g}]",
                f"[{u.lower:g}, {u.upper:g}] {unit}", "of its half-range",
                ("joints", i, "position_limits")))
    for field, mine, theirs, tol, what in (
            ("velocity_limit", j.velocity_limit, u.velocity, absolute, speed),
            ("effort_limit", j.effort_limit, u.effort, 0.0, "N·m" if rotary else "N")):
        if mine is None or theirs is None or theirs <= 0:
            continue
        verdict = _looser(theirs, mine, 1, tol, theirs)
        if verdict is not None:
            out.append(_limit_finding(ctx, verdict, j.name, field, f"{mine:g}",
                                      f"{theirs:g} {what}", "of it", ("joints", i, field)))
    return out


def _looser(theirs: float, mine: float, sign: int, absolute: float,
            scale: float) -> tuple[str, float] | None:
    """None when ``mine`` is the URDF's bound (at print precision) or tighter; else
    (code, fraction of ``scale`` it is looser by). ``sign`` +1: an upper bound."""
    if same_number(mine, theirs, absolute):
        return None
    excess = (mine - theirs) * sign
    if excess <= 0:
        return None
    fraction = excess / scale if scale > 0 else math.inf
    return ("OR344" if fraction <= JUDGE_FRACTION else "OR340", fraction)


def _rank(v: tuple[str, float] | None) -> float:
    return -1.0 if v is None else v[1]


def _limit_finding(ctx: LintInput, verdict: tuple[str, float], name: str, field: str,
                   mine: str, theirs: str, of: str,
                   key: tuple[str | int, ...]) -> Diagnostic:
    code, fraction = verdict
    verb = "are" if field == "position_limits" else "is"
    if code == "OR344":
        return ctx.report_source(
            code, f"joint '{name}' {field} {mine} {verb} looser than the URDF's {theirs} by "
            f"{fraction:.1%} {of} (more than print precision, within "
            f"{JUDGE_FRACTION:.0%}): the kernel enforces robot.yaml's value",
            key, "decide which file is right (datasheet or derated URDF) and make them agree")
    return ctx.report_source(
        code, f"joint '{name}' {field} {mine} {verb} looser than the URDF's {theirs} by "
        f"{fraction:.0%} {of} (more than {JUDGE_FRACTION:.0%})", key,
        "the kernel's envelope must not exceed the robot's own limits")


def _mapping_finding(ctx: LintInput, robot: UpstreamRobot, mapping: NameMap) -> Diagnostic:
    renamed = dict(mapping.pairs)
    key: tuple[str | int, ...] = ("base_frame",)
    if robot.base_frame not in renamed:
        key = next((("joints", i, f) for i, j in enumerate(robot.joints)
                    for f in ("name", "parent_link", "child_link")
                    if getattr(j, f) in renamed), ("joints",))
    which = ("robot.yaml's names carry the {} '{}' that the URDF's lack"
             if mapping.side == "robot.yaml"
             else "the URDF's names carry the {} '{}' that robot.yaml's lack")
    pairs = ", ".join(f"{a} -> {b}" for a, b in mapping.pairs)
    return ctx.report_source(
        "OR346", which.format(mapping.kind, mapping.affix)
        + f" ({len(mapping.pairs)} names: {pairs}); the rest of the check used that mapping",
        key, "rename one side, or vendor the URDF generated with the same "
        f"{mapping.kind} (xacro prefix argument), so TF frames and joints[] agree")


def _closest_hint(name: str, urdf: UrdfFacts) -> str:
    close = difflib.get_close_matches(name, [u.name for u in urdf.joints], n=1, cutoff=0.6)
    return f"did you mean '{close[0]}'?" if close else "name the URDF joint this one drives"
