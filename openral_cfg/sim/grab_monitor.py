"""The grab's referee: MuJoCo ground truth, read by the runner only (never by the task).

Every tick it records the target object's height (its centre of mass) and every contact
the robot takes part in. A contact is allowed iff it is a finger (the body of a gripper
joint) with the target object, or the base body with a plane of the world (the floor);
anything else fails the grab. Success: the task ended ``done``, the object ends at least
``min_lift_m`` above its rest height and stayed so over the last ``hold_s``, no forbidden
contact, no E-stop.

In a DDS run the referee ticks in the simulator's process (the one holding MjData), and
``measured()`` carries what it measured to the run in that process's result file, where
``MeasuredGrab`` makes the same report by the same ``report`` rule.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import mujoco
import numpy as np

from openral_cfg.contracts.report import GrabContact, GrabGraspEvent, GrabPhase, GrabReport
from openral_cfg.kinds.mujoco_sim import MujocoSimParams
from openral_cfg.sim.world import SimWorld

MIN_LIFT_M = 0.05
HOLD_S = 1.0


class GrabMonitor:
    def __init__(self, world: SimWorld, sim: MujocoSimParams, label: str) -> None:
        self.world, self.label = world, label
        m = world.model
        self.object_body = world.objects.get(label)
        k = next((k for k, lab in world.labels.items() if lab == label), None)
        self.object_geoms = (set(np.flatnonzero(world.geom_label_ids == k).tolist())
                             if k is not None else set())
        self.robot_geoms = set(int(g) for g in world.robot_geom_ids)
        fingers = {int(m.jnt_bodyid[world.joint_id(j.sim_joint_name)])
                   for j in sim.joints if j.role == "gripper"}
        self.finger_geoms = {g for g in self.robot_geoms if int(m.geom_bodyid[g]) in fingers}
        base = world.body_id(sim.base_body)
        self.base_geoms = {g for g in self.robot_geoms if int(m.geom_bodyid[g]) == base}
        self.floor_geoms = {g for g in range(m.ngeom) if int(m.geom_bodyid[g]) == 0
                            and int(m.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_PLANE)}
        self.rest = self.height()
        self.contacts: dict[tuple[int, int], GrabContact] = {}
        self.recent: deque[tuple[float, float]] = deque()

    def height(self) -> float | None:
        """The object's centre of mass, not its body origin: an object that turns in the
        hand keeps its height. (The kitchen's bodies have their origin at the bottom: an
        apple pinched from above rolled between the pads during the hold, its origin
        went 0.983 -> 0.910 -> 0.977 m within 0.6 s while it stayed in the hand, and
        the grab was judged not held.)"""
        if self.object_body is None:
            return None
        return float(self.world.data.xipos[self.object_body][2])

    def tick(self, t: float) -> None:
        d = self.world.data
        z = self.height()
        if z is not None:
            self.recent.append((t, z))
            while self.recent and self.recent[0][0] < t - HOLD_S:
                self.recent.popleft()
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            r1, r2 = g1 in self.robot_geoms, g2 in self.robot_geoms
            if not (r1 or r2):
                continue
            robot, other = (g1, g2) if r1 else (g2, g1)
            if (robot, other) in self.contacts:
                continue
            allowed = ((robot in self.finger_geoms and other in self.object_geoms)
                       or (robot in self.base_geoms and other in self.floor_geoms))
            self.contacts[(robot, other)] = GrabContact(
                robot_geom=self._name(robot), other_geom=self._name(other), first_s=round(t, 4),
                allowed=allowed)

    def snapshot(self, width: int = 640, height: int = 480) -> np.ndarray:
        """An RGB picture of the object and the hand from a free camera beside them (for
        grab.png and the README; the task never sees it)."""
        m, d = self.world.model, self.world.data
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        target = d.xpos[self.object_body] if self.object_body is not None else d.xpos[0]
        cam.lookat[:] = target + np.array([0.0, 0.0, 0.05])
        # From the robot's side and to its right, a little above: the room behind the
        # object is the counter and the wall, not the robot.
        cam.distance, cam.azimuth, cam.elevation = 0.9, 35.0, -12.0
        width = min(width, int(m.vis.global_.offwidth))
        height = min(height, int(m.vis.global_.offheight))
        renderer = mujoco.Renderer(m, height, width)
        try:
            renderer.update_scene(d, cam)
            return renderer.render().copy()
        finally:
            renderer.close()

    def measured(self) -> dict[str, Any]:
        """Everything ``report`` reads, as JSON (floats round-trip exactly)."""
        return {"label": self.label, "rest": self.rest, "final": self.height(),
                "recent": [[t, z] for t, z in self.recent],
                "contacts": [c.model_dump(mode="json") for c in self.contacts.values()]}

    def _name(self, g: int) -> str:
        m = self.world.model
        body = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g])) or "world"
        geom = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
        return f"{body}/{geom}"

    def report(self, outcome: str, phases: tuple[GrabPhase, ...], estop: bool,
               accepted: int, rejected: dict[str, int], exclusion_ticks: int,
               grasp_events: tuple[GrabGraspEvent, ...] = ()) -> GrabReport:
        final = self.height()
        low = min((z for _, z in self.recent), default=None)
        failures = []
        if outcome != "done":
            failures.append(f"the task did not finish: {outcome or 'still running'}")
        if self.rest is None or final is None or low is None:
            failures.append(f"no scene object labelled {self.label!r} to measure")
        elif low < self.rest + MIN_LIFT_M:
            failures.append(f"the object was not held {MIN_LIFT_M * 100:.0f} cm above rest for "
                            f"the last {HOLD_S:.0f} s (lowest {(low - self.rest) * 100:+.1f} cm)")
        bad = [c for c in self.contacts.values() if not c.allowed]
        if bad:
            failures.append(f"{len(bad)} forbidden contact(s), first {bad[0].robot_geom} with "
                            f"{bad[0].other_geom} at {bad[0].first_s:.2f} s")
        if estop:
            failures.append("the kernel E-stopped")
        lift = next((p.start_s for p in phases if p.phase == "lift"), None)
        return GrabReport(
            label=self.label, success=not failures, outcome=outcome or "still running",
            failures=tuple(failures), phases=phases, time_to_grasp_s=lift,
            rest_height_m=None if self.rest is None else round(self.rest, 5),
            final_height_m=None if final is None else round(final, 5),
            min_height_last_1s_m=None if low is None else round(low, 5),
            contacts=tuple(sorted(self.contacts.values(), key=lambda c: c.first_s)),
            kernel_estop=estop, kernel_accepted=accepted, kernel_rejected=dict(rejected),
            grasp_exclusion_ticks=exclusion_ticks, grasp_events=grasp_events)


class MeasuredGrab(GrabMonitor):
    """A GrabMonitor's measurement (``GrabMonitor.measured``) away from its world: the same
    ``report``, by the same rule, for a run whose simulator ran in another process."""

    def __init__(self, measured: dict[str, Any]) -> None:  # no world: nothing to measure
        self.label = str(measured["label"])
        rest, final = measured.get("rest"), measured.get("final")
        self.rest = None if rest is None else float(rest)
        self._final = None if final is None else float(final)
        self.recent = deque((float(t), float(z)) for t, z in measured.get("recent") or ())
        self.contacts = {(i, 0): GrabContact.model_validate(c)
                         for i, c in enumerate(measured.get("contacts") or ())}

    def height(self) -> float | None:
        return self._final

    def tick(self, t: float) -> None:
        raise RuntimeError("a measured grab has no world to measure")

    def snapshot(self, width: int = 640, height: int = 480) -> np.ndarray:
        raise RuntimeError("a measured grab has no world to render")
