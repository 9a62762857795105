"""The main loop's side of a camera rendered in the perception worker (``--pipeline on``).

A pipelined run whose plan names ``pipeline.worker_cameras`` (compiler/pipeline.py), and
whose recorder or live view reads none of them, does not render those depth cameras on
the main loop: the sensor bridge hands the stage a ``RenderJob`` (the camera, the tick's
time and the ``KinematicState`` the frame is rendered from) at its place in the tick, and
the worker renders it with its own copy of the world (components/worker_render.py) and
publishes the bridge's messages on its bus, at that place, before its components step.

Bit identity. After ``mj_step(m, d, nstep=N)`` MjData's kinematic arrays (geom_xpos,
cam_xpos, ...), which is what ``mjv_updateScene`` reads, are those the last substep's
``mj_forward`` computed, from the qpos *before* that substep's integration, not from the
final qpos. So the simulator steps N - 1, takes the state, steps once more (the binding's
``nstep`` is that loop: the physics is the same), and the worker recomputes every
position-dependent quantity from that state with ``mj_fwdPosition``: the same functions
of the same inputs on the same model, so the same arrays and the same pixels. The model
is compared too (``model_fingerprint``, once, before the first frame).
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # MuJoCo loads where a model is at hand, not with the pipeline
    import mujoco


@dataclass(frozen=True)
class KinematicState:
    """Everything a render's kinematics are computed from: joint positions and the mocap
    bodies' poses (the model is the worker's own, compared once)."""

    qpos: np.ndarray
    mocap_pos: np.ndarray
    mocap_quat: np.ndarray

    @classmethod
    def of(cls, data: mujoco.MjData) -> KinematicState:
        return cls(data.qpos.copy(), data.mocap_pos.copy(), data.mocap_quat.copy())

    def apply(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Put this state into ``data`` and recompute what a render reads from it."""
        data.qpos[:] = self.qpos
        data.mocap_pos[:] = self.mocap_pos
        data.mocap_quat[:] = self.mocap_quat
        import mujoco

        mujoco.mj_fwdPosition(model, data)


@dataclass(frozen=True)
class RenderJob:
    """Render ``sensor`` at sim time ``t`` from ``state``, in the worker."""

    sensor: str
    t: float
    state: KinematicState


@dataclass(frozen=True)
class RenderSetup:
    """The main loop's model, as the bridge configured it: the worker refuses to render
    from a model that differs (a world composed by a test, a changed MJCF)."""

    fingerprint: str


def model_fingerprint(model: mujoco.MjModel) -> str:
    """sha256 of the model's binary form (~1 ms for the kitchen): equal iff the models
    are, including the offscreen settings the bridge writes into ``model.vis``."""
    import mujoco

    buf = np.zeros(mujoco.mj_sizeModel(model), dtype=np.uint8)
    mujoco.mj_saveModel(model, None, buf)
    return hashlib.sha256(buf.tobytes()).hexdigest()


@dataclass
class RenderOffload:
    """Set on the run's ``SimHost`` by the pipeline stage: which cameras its worker
    renders, and where the bridge hands their jobs (the stage's input record, in publish
    order). ``published``: the messages each hand-over stands for, per topic (the run
    report's topic counts: the worker publishes them on its own bus)."""

    cameras: frozenset[str]
    hand_over: Callable[[RenderJob | RenderSetup], None]
    published: dict[str, int] = field(default_factory=dict)

    def count(self, topics: tuple[str | None, ...]) -> None:
        for topic in topics:
            if topic is not None:
                self.published[topic] = self.published.get(topic, 0) + 1
