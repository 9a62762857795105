"""task_controller: holds the home configuration, optionally plays a timed script.

It publishes a JointCommand on ``command_topic`` every tick; the safety kernel is its only
reader, so nothing it sends reaches the robot unchecked.

Script semantics: waypoints are the home configuration at t = 0 followed by the script's
targets in time order. Between consecutive waypoints each joint is interpolated linearly
in time; two targets with the same ``t`` make a step (the later one wins from that time
on). A joint a target does not name keeps its previous waypoint value. After the last
target the controller holds it. The published names are home's joints plus every joint a
target names, sorted, so the command layout never changes during a run.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from openral_cfg.compiler.params import TaskControllerParams
from openral_cfg.runtime.component import Component
from openral_cfg.runtime.messages import JointCommand, JointState


def waypoint_table(params: TaskControllerParams) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
    """(names, times (W,), positions (W, n)): the script as dense waypoints."""
    targets = sorted(params.script, key=lambda s: s.t)  # stable: equal t keep their order
    names = tuple(sorted(set(params.home_joint_positions).union(
        *(s.positions for s in targets))))
    col = {n: i for i, n in enumerate(names)}
    current = np.array([params.home_joint_positions.get(n, 0.0) for n in names])
    times, rows = [0.0], [current.copy()]
    for target in targets:
        for name, value in target.positions.items():
            current[col[name]] = value
        times.append(target.t)
        rows.append(current.copy())
    return names, np.array(times), np.stack(rows)


def sample(times: np.ndarray, rows: np.ndarray, t: float) -> np.ndarray:
    """Positions at time ``t``: linear between waypoints, the last row past the end.
    ``side="right"`` makes a repeated time select its last waypoint (a step)."""
    k = int(np.searchsorted(times, t, side="right"))
    if k >= len(times):
        return rows[-1]
    t0, t1 = times[k - 1], times[k]
    u = (t - t0) / (t1 - t0)  # t1 > t0 here: equal times were stepped over by side="right"
    return rows[k - 1] + u * (rows[k] - rows[k - 1])


class TaskController(Component[TaskControllerParams]):
    params_model = TaskControllerParams

    def __init__(self, node: Any, ctx: Any) -> None:
        super().__init__(node, ctx)
        self.names, self._times, self._rows = waypoint_table(self.params)
        self.published = 0
        self._out = self.ports.publisher(self.params.command_topic)
        # The measured state, for tasks that close the loop on it (the scripted
        # controller only keeps the newest; it plays its script open loop).
        self._states = self.ports.subscribe(self.params.joint_states_topic)
        self.joint_state: JointState | None = None

    def step(self, t: float) -> None:
        for msg in self._states.drain():
            self.joint_state = msg
        if not self.names:
            return
        positions = np.array(sample(self._times, self._rows, t))  # copy: messages are kept
        self._out.publish(JointCommand(stamp=t, names=self.names, positions=positions,
                                          source=self.name))
        self.published += 1
