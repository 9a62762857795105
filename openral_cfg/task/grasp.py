"""Grasp choice from a recalled object's centre and extent (map frame), no ground truth.

The lifted extent is the bounding box of the object's occupied voxels, so each side is
about one voxel larger than the object (a 6.6 cm can reads ~17 cm at 5 cm cells). The
size estimate is therefore ``extent - resolution``, and it is only trusted to refuse an
object that is clearly wider than the open gripper.

Which grasp:
- **top_down** (hand pointing down, fingers closing horizontally across the direction
  from the base to the object) whenever the space above the object is free for the hand
  and wrist (``overhead_clearance_m``): every kitchen object here.
- **side** (hand horizontal, pointing from the base at the object, fingers closing
  horizontally) when something is above the object (a shelf), so the hand cannot come
  from above.
The pad centre (TCP) goes as far below the estimated top as the hand's underside allows
(it stays ``hand_clearance_m`` above the top), but never so low that the fingertips reach
the estimated support surface.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

GraspKind = Literal["top_down", "side"]


# The hand's underside over the object's estimated top. The top is a 5 cm voxel box's
# (its true height anywhere in the top cell), so this is a compromise (issue 18): 8 mm
# held the apple across its widest part but put the hand on the can's lid in 8 of 10
# noisy seeds; 2 cm holds the can and the mug 10/10 and the apple by its upper half.
# Geometry from depth (issue 17) is what removes the trade-off.
HAND_CLEARANCE_M = 0.02
# The hand's underside over a measured top (the object's own box from depth, to a few mm).
MEASURED_TOP_CLEARANCE_M = 0.01


@dataclass(frozen=True)
class GripperModel:
    max_opening_m: float  # between the finger pads, fully open
    finger_half_length_m: float  # pad centre to fingertip
    hand_depth_m: float  # pad centre to the hand's underside (what must clear the top)
    hand_half_thickness_m: float = 0.025  # the hand's half size along the tilt direction


@dataclass(frozen=True)
class GraspChoice:
    kind: GraspKind
    tcp: np.ndarray  # (3,) map frame, the pad centre at the grasp
    approach: np.ndarray  # (3,) unit, the hand's pointing direction
    closing: np.ndarray  # (3,) unit, the fingers' travel axis
    pregrasp: np.ndarray  # (3,) tcp moved back along -approach
    lift: np.ndarray  # (3,) tcp raised by the lift height
    est_size: np.ndarray  # (3,) estimated object size
    reason: str
    turned: bool = False  # top-down with the fingers a quarter turn round (a fallback)


@dataclass(frozen=True)
class GraspRefusal:
    reason: str
    # task/grab.AbortKind: "too_wide" (the width), "no_base_pose" (at the base's position)
    kind: Literal["too_wide", "no_base_pose"] = "too_wide"


def estimate_size(extent: np.ndarray, resolution: float) -> np.ndarray:
    return np.maximum(np.asarray(extent, dtype=float) - resolution, 0.5 * resolution)


# A measured footprint longer than wide by this much has an axis worth closing across.
ELONGATED_BY_M = 0.02
# How far a top-down grasp's pads may sit from the measured centre along their faces (the
# horizontal axis across the closing one). A thin part meets the 2.2 cm pad off its middle
# and is squeezed out sideways: the bottle's neck (1.2 cm in radius) slipped from pads on
# the voxel box's centre, 1.3-1.6 cm off it along their faces, in 2 of 20 placements. At
# 5 mm the contact's normal is 25 deg off the closing axis on the neck, within friction 1.
FACE_SLACK_M = 0.005


@dataclass(frozen=True)
class MeasuredBox:
    """The object's own box from the depth cloud (perception/geometry.py), map frame:
    its centre, (along its axis, across it, height) and the axis's heading."""

    centre: np.ndarray
    size: np.ndarray
    yaw: float

    def width_along(self, u: np.ndarray) -> float:
        """The object's extent along the horizontal unit vector ``u``: the box's projection
        for an elongated object; for a round one (sides within ELONGATED_BY_M) its longer
        side whatever ``u``, since a rotated box's projection would overstate a round
        object's width by up to 41 % (the box's heading is arbitrary there)."""
        if self.size[0] - self.size[1] <= ELONGATED_BY_M:
            return float(max(self.size[0], self.size[1]))
        a = np.array([np.cos(self.yaw), np.sin(self.yaw)])
        b = np.array([-a[1], a[0]])
        return float(abs(u[:2] @ a) * self.size[0] + abs(u[:2] @ b) * self.size[1])


def grasp_options(centre: np.ndarray, extent: np.ndarray, resolution: float,
                  base_xy: np.ndarray, gripper: GripperModel, *, overhead_free: bool,
                  tilts_rad: tuple[float, ...] = (0.0,), pregrasp_m: float = 0.10,
                  lift_m: float = 0.10, hand_clearance_m: float = HAND_CLEARANCE_M,
                  fingertip_clearance_m: float = 0.012,
                  min_grip_m: float = 0.02,
                  side_pitches_rad: tuple[float, ...] = (0.0,),
                  measured: MeasuredBox | None = None,
                  measured_heights: bool = False) -> list[GraspChoice] | GraspRefusal:
    """The grasps to try for an object seen from ``base_xy``, preferred first: top-down
    (upright, then tilted back toward the base by each of ``tilts_rad``) when the space
    above is free, then from the side at a few heights. The planner takes the first one
    the arm can reach without coming near other voxels.

    With ``measured`` (the object's own box), the width (and a refusal with its number),
    the closing axis of an elongated object, the pads' place across their closing axis
    and, for a side grasp, how deep along the approach (the palm short of its near face)
    come from it; the heights stay the voxel box's unless ``measured_heights``. Without,
    everything is the voxel box's (``estimate_size``), whose width is only trusted to
    refuse an object clearly wider than the gripper.

    ``measured_heights``: the heights come from the measured box too, its top and its
    bottom on the support. The voxel box's top is anywhere in its top cell: the banana's
    (3.6 cm tall) read 0.967 m against its true 0.936, and its pads closed 2.4 cm over
    it; its bottom, in the cell under the counter's top, let the fingertips aim below
    the counter. The planner asks for it only where that error is most of the object
    (GrabTask: lower than a cell, with the kernel's voxel check off)."""
    voxel_size = estimate_size(extent, resolution)
    if measured is not None:
        # How wide from the measured box; how high from the voxel box, as the clearance
        # checks see the object (a measured top puts the fingers deeper, into the
        # clearance of the support's top cells: the apple found no plan in 9 of 10 seeds
        # with the measured top and 1 cm over it). The pads move toward the measured
        # centre only beyond their slack (pads_xy, below).
        centre = np.asarray(centre, dtype=float)
        size = np.array([measured.size[0], measured.size[1], voxel_size[2]])
        if measured_heights:
            centre = np.array([centre[0], centre[1], float(measured.centre[2])])
            size[2] = float(measured.size[2])
        narrowest = float(min(size[0], size[1]))
        if narrowest > gripper.max_opening_m:
            return GraspRefusal(f"is {narrowest * 100:.1f} cm across at its narrowest; the "
                                f"gripper opens {gripper.max_opening_m * 100:.1f} cm")

        def width(u: np.ndarray) -> float:
            return measured.width_along(u)
    else:
        centre = np.asarray(centre, dtype=float)
        size = voxel_size
        if min(size[0], size[1]) > gripper.max_opening_m + resolution:
            return GraspRefusal(f"has an estimated width of {min(size[:2]):.3f} m, wider "
                                f"than the gripper opens ({gripper.max_opening_m:.3f} m)")

        def width(u: np.ndarray) -> float:
            return float(np.abs(u) @ size)
    to_obj = centre[:2] - np.asarray(base_xy, dtype=float)
    dist = float(np.linalg.norm(to_obj))
    if dist < 1e-6:
        return GraspRefusal("is at the base's own position", "no_base_pose")
    forward = np.array([to_obj[0] / dist, to_obj[1] / dist, 0.0])
    across = np.array([-forward[1], forward[0], 0.0])
    # An elongated object is closed across its short axis; otherwise across the approach,
    # so the arm's wrist stays unrolled. Measured: across the box's axis when it is longer
    # than wide by ELONGATED_BY_M. From voxels: map axes, xy sizes a voxel apart.
    closing = across
    elongated = measured is not None and size[0] - size[1] > ELONGATED_BY_M
    if measured is not None:
        if elongated:
            closing = np.array([-np.sin(measured.yaw), np.cos(measured.yaw), 0.0])
    elif abs(size[0] - size[1]) > resolution:
        closing = np.array([1.0, 0.0, 0.0]) if size[0] < size[1] else np.array([0.0, 1.0, 0.0])
    lifted_xy = centre[:2].copy()

    def pads_xy(axis: np.ndarray, along_faces: bool = False) -> np.ndarray:
        """Where the pads centre for fingers closing along ``axis``: the lifted centre, on
        which the voxel box (the exclusion every clearance check takes) is centred, moved
        across the pads only as far as the measured centre is beyond the pads' slack
        (half the opening left beside the measured width, less 3 mm): a lift off by more
        than that puts a finger on the rim. With ``along_faces`` (top-down), also along
        the pads' faces as far as it is beyond FACE_SLACK_M. These are the least moves
        that land the pads on the object, so the grasp stays as near as it can to the
        lifted centre the clearance checks and the exclusion box are centred on. Not
        along an elongated object's axis: there the object runs along the pads' faces
        anyway, and its measured centre is the least sure (a banana measured 7 cm long,
        19 cm in truth, its centre 7 cm from the banana body's origin; with the pads
        moved there it was not lifted)."""
        if measured is None:
            return lifted_xy
        to_measured = np.asarray(measured.centre[:2], dtype=float) - lifted_xy
        slack = max((gripper.max_opening_m - measured.width_along(axis)) / 2 - 0.003, 0.0)
        moves = [(axis[:2], slack)]
        if along_faces and not elongated:
            moves.append((np.array([-axis[1], axis[0]]), FACE_SLACK_M))
        xy = lifted_xy.copy()
        for unit, allowed in moves:
            off = float(to_measured @ unit)
            xy = xy + float(np.sign(off)) * max(abs(off) - allowed, 0.0) * unit
        return xy

    top = centre[2] + size[2] / 2
    bottom = centre[2] - size[2] / 2
    # What the hand's underside must clear: hand_clearance_m over the voxel box's top, and
    # MEASURED_TOP_CLEARANCE_M over the measured top (a box from the depth image at full
    # resolution: its top is good to a few mm, the voxel box's to a cell). A thin neck
    # fills its top cells only in part: the bottle's voxel top read 2.1 cm below its cap
    # and the palm met the cap in 4 of 11 back-counter placements. The apple's measured
    # top, 0.5-1 cm over its voxel top, with 2 cm over it held the apple too high to lift
    # it; 1 cm leaves the voxel rule in force there. ``hand_top`` is the top the
    # underside is placed against with hand_clearance_m.
    hand_top = top if measured is None else max(
        top if not measured_heights else -np.inf,
        float(measured.centre[2] + measured.size[2] / 2)
        + MEASURED_TOP_CLEARANCE_M - hand_clearance_m)
    lowest = bottom + gripper.finger_half_length_m + fingertip_clearance_m
    lift = np.array([0.0, 0.0, lift_m])
    out: list[GraspChoice] = []
    down = np.array([0.0, 0.0, -1.0])
    # Top-down with ``closing``, upright and tilted; then with the fingers a quarter turn
    # round, upright only (a tilt about an axis along forward would be a roll), if the
    # object may fit that way too (the width test above, on that axis): the hand's length
    # and the fingers then lie clear of what is beside the object along the first axis
    # (a voxel left where it stood before it was moved). Those are marked ``turned``: the
    # planner tries them only after every other grasp from every standoff.
    quarter = np.array([-closing[1], closing[0], 0.0])
    axes = [(closing, tilts_rad, "")]
    if width(quarter) <= gripper.max_opening_m + (0.0 if measured is not None else resolution):
        axes.append((quarter, (0.0,), ", fingers turned a quarter"))
    for axis, tilts, turned in (axes if overhead_free else []):
        for tilt in tilts:
            if tilt and abs(float(axis @ forward)) > 0.5:
                continue  # the tilt is about the closing axis; along forward it is a roll
            # As deep as the hand's underside allows: it stays hand_clearance_m above the
            # top, and a tilted hand's lower edge hangs lower by its half thickness.
            under = (gripper.hand_depth_m * np.cos(tilt)
                     - gripper.hand_half_thickness_m * np.sin(tilt))
            z = max(hand_top - (under - hand_clearance_m), lowest)
            # (With measured heights the grip is of the measured top: hand_top is where
            # the underside rule is anchored, a centimetre under it.)
            grip_top = top if measured_heights else hand_top
            if grip_top - (z - gripper.finger_half_length_m * np.cos(tilt)) < min_grip_m:
                continue  # the pads would hold less than min_grip_m of the object
            tcp = np.array([*pads_xy(axis, along_faces=True), z])
            # Tilted about the closing axis, the wrist leans back toward the base: the
            # same pads-across grasp, reached from a little closer.
            approach = down * np.cos(tilt) + forward * np.sin(tilt)
            out.append(GraspChoice(
                "top_down", tcp, approach, axis, tcp - approach * pregrasp_m, tcp + lift,
                size, "top-down: free space above the object"
                + (f", tilted {np.degrees(tilt):.0f} deg" if tilt else "") + turned,
                bool(turned)))
    # From the side: pointing from the base at the object, fingers closing across; high
    # on the object first (the wrist stays clear of the support). Horizontal first, then
    # pitched down about the closing axis, which raises the wrist and forearm behind the
    # hand (over a counter's edge) while the pads still close on the object's side.
    # The pads go to the object's middle, unless the palm would then come within
    # MEASURED_TOP_CLEARANCE_M of it: an object deeper along the approach than twice
    # (hand_depth_m − that), 3.1 cm, is held nearer its front, the palm that far short of
    # its measured box's near face. (The voxel box, twice the object's size, would put
    # the pads in front of it: without a measured box the pads stay on the middle.) The
    # mug's side grasp, its pads on the centre, put the palm 1.5 cm into its wall.
    near = (None if measured is None else
            float(measured.centre[:2] @ forward[:2]) - measured.width_along(forward) / 2)
    for f in (0.9, 0.7, 0.5):
        z = max(bottom + f * size[2], lowest)
        if z > top - 0.01:
            continue
        for pitch in side_pitches_rad:
            approach = forward * np.cos(pitch) + down * np.sin(pitch)
            tcp = np.array([*pads_xy(across), z])
            if near is not None:
                deepest = near + gripper.hand_depth_m * np.cos(pitch) - MEASURED_TOP_CLEARANCE_M
                tcp[:2] -= max(float(tcp[:2] @ forward[:2]) - deepest, 0.0) * forward[:2]
            out.append(GraspChoice(
                "side", tcp, approach, across, tcp - approach * pregrasp_m, tcp + lift, size,
                "from the side" + ("" if overhead_free else ": something is above the object")
                + f", at {f:.0%} of its height"
                + (f", pitched down {np.degrees(pitch):.0f} deg" if pitch else "")))
    return out


def overhead_is_free(points_map: np.ndarray, centre: np.ndarray, extent: np.ndarray,
                     clearance_m: float, resolution: float,
                     measured_top: float | None = None) -> bool:
    """No occupied voxel centre (map frame, (k, 3)) above the object's estimated top
    within ``clearance_m``, over the object's footprint grown by one voxel.

    ``measured_top``: the object's own top from its measured box. The cell that holds it
    is the object's, not something above it: a bottle's voxel box (its lifts' cells)
    read its top at 1.008 m while its cap, measured at 1.061, filled the cell 1.05–1.10
    above, and the grasp took that cell for a shelf and went in from the side, palm on
    the cap (`openral bench grab --objects bottle`, placement 2)."""
    if len(points_map) == 0:
        return True
    size = estimate_size(extent, resolution)
    half = size[:2] / 2 + resolution
    top = centre[2] + size[2] / 2 + resolution
    if measured_top is not None:
        top = max(top, measured_top + resolution / 2)
    above = ((np.abs(points_map[:, 0] - centre[0]) <= half[0])
             & (np.abs(points_map[:, 1] - centre[1]) <= half[1])
             & (points_map[:, 2] > top) & (points_map[:, 2] <= top + clearance_m))
    return not bool(above.any())


def standoff_candidates(obj_xy: np.ndarray, base_xy: np.ndarray, distances: tuple[float, ...],
                        n_dirs: int = 16, base_yaw: float = 0.0,
                        turn_cost_m_per_rad: float = 0.3) -> list[tuple[float, float, float]]:
    """Base poses (x, y, yaw) facing the object at each distance and direction, cheapest
    first: distance from the current base position plus a cost per radian of turning."""
    obj_xy = np.asarray(obj_xy, dtype=float)
    out = []
    for d in distances:
        for k in range(n_dirs):
            a = 2 * np.pi * k / n_dirs
            p = obj_xy - d * np.array([np.cos(a), np.sin(a)])
            out.append((float(p[0]), float(p[1]), float(a)))
    def cost(c: tuple[float, float, float]) -> float:
        turn = abs(np.arctan2(np.sin(c[2] - base_yaw), np.cos(c[2] - base_yaw)))
        return float(np.hypot(c[0] - base_xy[0], c[1] - base_xy[1])) + turn_cost_m_per_rad * turn

    out.sort(key=lambda c: (cost(c), c[2]))
    return out
