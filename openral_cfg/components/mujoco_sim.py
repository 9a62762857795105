"""mujoco_sim: owns the composed world, advances physics, publishes state and odometry TF.

The robot is commanded only through ``params.command_topic`` (the safety kernel's output
in every plan): the component subscribes to that one topic and nothing else, so a command
published anywhere upstream of the kernel can never reach an actuator.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import PurePosixPath

import mujoco
import numpy as np

from openral_cfg.compiler.plan import ComponentNode
from openral_cfg.contracts.messages import JointCommand, JointState, TFMessage, TransformStamped
from openral_cfg.description.scene import scene_path
from openral_cfg.kinds.mujoco_sim import MujocoSimParams
from openral_cfg.runtime.component import Component, RuntimeContext
from openral_cfg.runtime.render_offload import KinematicState
from openral_cfg.sim.world import SimWorld, compose

_ONE_DOF = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))


@dataclass(frozen=True)
class _JointIndex:
    """Per robot.yaml joint, where its state lives in MjData (vectors in joint order)."""

    names: tuple[str, ...]
    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    actuator: np.ndarray  # position actuator id, -1 if the joint has none


def _one_dof(world: SimWorld, sim_name: str) -> int:
    jid = world.joint_id(sim_name)
    if int(world.model.jnt_type[jid]) not in _ONE_DOF:
        raise ValueError(f"MJCF joint {sim_name!r} is not a hinge or slide joint")
    return jid


def index_joints(world: SimWorld, params: MujocoSimParams) -> _JointIndex:
    ids = [_one_dof(world, j.sim_joint_name) for j in params.joints]
    acts = [world.position_actuator(jid) for jid in ids]
    return _JointIndex(
        names=tuple(j.name for j in params.joints),
        qpos_adr=np.asarray(world.model.jnt_qposadr[ids], dtype=np.int64),
        dof_adr=np.asarray(world.model.jnt_dofadr[ids], dtype=np.int64),
        actuator=np.array([-1 if a is None else a for a in acts], dtype=np.int64),
    )


def robot_name_of(robot_mjcf: str) -> str:
    """robots/<name>/<file>.xml: the folder is the robot's name (scene start overrides use it)."""
    return PurePosixPath(robot_mjcf).parts[0]


def base_pose(world: SimWorld, body_id: int) -> np.ndarray:
    """T_world_from_body from the live pose."""
    t = np.eye(4)
    t[:3, :3] = world.data.xmat[body_id].reshape(3, 3)
    t[:3, 3] = world.data.xpos[body_id]
    return t


class MujocoSim(Component[MujocoSimParams]):
    params_model = MujocoSimParams

    def __init__(self, node: ComponentNode, ctx: RuntimeContext) -> None:
        super().__init__(node, ctx)
        p = self.params
        # Composed here (not in start) so it exists before any component's start();
        # a world put in the sim host beforehand (tests, benchmarks) is reused as is.
        world = ctx.sim.world
        if world is None:
            scene = scene_path(ctx.scenes_dir, p.scene) if p.scene else None
            world = compose(scene, ctx.robots_dir / p.robot_mjcf, robot_name_of(p.robot_mjcf),
                            physics_dt=p.physics_dt, start_name=p.start)
            ctx.sim.world = world
        else:
            world.model.opt.timestep = p.physics_dt
        self.world: SimWorld = world
        self.joints = index_joints(world, p)
        self._slot = {name: i for i, name in enumerate(self.joints.names)}
        self._base_id = world.body_id(p.base_body)
        self._commands = self.ports.subscribe(p.command_topic)
        self._joint_states = self.ports.publisher(p.joint_states_topic)
        self._tf = self.ports.tf_broadcaster()
        self._tf_static = self.ports.tf_broadcaster(static=True)
        self._steps = 0  # physics steps taken; time = steps * dt, free of float drift
        self.ignored_commands = 0  # targets for joints without a position actuator

    def start(self) -> None:
        m, d, j = self.world.model, self.world.data, self.joints
        for name, value in self.params.home_joint_positions.items():
            if name not in self._slot:
                raise ValueError(f"home_joint_positions names {name!r}, not a simulated joint")
            d.qpos[j.qpos_adr[self._slot[name]]] = value
        # Every servo holds where its joint starts; ctrl = 0 would yank joints whose
        # start is not zero.
        has = j.actuator >= 0
        d.ctrl[j.actuator[has]] = d.qpos[j.qpos_adr[has]]
        mujoco.mj_forward(m, d)
        self._keep_kinematics()
        # In sim map, odom and the MuJoCo world coincide (REP-105 with perfect odometry):
        # a fixed transform, published once on /tf_static.
        self._tf_static.publish(TFMessage(stamp=0.0, transforms=(
            TransformStamped(0.0, self.params.map_frame, self.params.odom_frame, np.eye(4)),)))

    def step(self, t: float) -> None:
        self._apply_commands()
        target = round(t / self.world.model.opt.timestep)
        if target > self._steps:
            self._advance(target - self._steps)
            self._steps = target
        self._publish(t)

    def _advance(self, nstep: int) -> None:
        m, d = self.world.model, self.world.data
        if self.ctx.sim.offload is None:
            mujoco.mj_step(m, d, nstep=nstep)
            return
        # A camera rendered elsewhere is rendered from the state the last substep's
        # kinematics were computed from (its qpos before integration), which the final
        # MjData no longer holds: stop one substep short to keep it. The binding's nstep
        # is this very loop, so the physics is the same (runtime/render_offload.py).
        if nstep > 1:
            mujoco.mj_step(m, d, nstep=nstep - 1)
        self._keep_kinematics()
        mujoco.mj_step(m, d)

    def _keep_kinematics(self) -> None:
        if self.ctx.sim.offload is not None:
            self.ctx.sim.kinematics = KinematicState.of(self.world.data)

    def _apply_commands(self) -> None:
        ctrl, act = self.world.data.ctrl, self.joints.actuator
        for cmd in self._commands.drain():  # oldest first: the newest target wins
            assert isinstance(cmd, JointCommand)
            unknown = [n for n in cmd.names if n not in self._slot]
            if unknown:
                raise ValueError(f"joint command from {cmd.source} names unknown joints {unknown}")
            slots = np.array([self._slot[n] for n in cmd.names], dtype=np.int64)
            targets = np.asarray(cmd.positions, dtype=float)
            if targets.shape != slots.shape or not np.all(np.isfinite(targets)):
                raise ValueError(f"joint command from {cmd.source} has bad positions")
            ok = act[slots] >= 0
            self.ignored_commands += int((~ok).sum())
            ctrl[act[slots[ok]]] = targets[ok]

    def _publish(self, t: float) -> None:
        p, d, j = self.params, self.world.data, self.joints
        self._joint_states.publish(JointState(
            stamp=t, names=j.names, positions=d.qpos[j.qpos_adr].copy(),
            velocities=d.qvel[j.dof_adr].copy(),
        ))
        self._tf.publish(TFMessage(stamp=t, transforms=(
            TransformStamped(t, p.odom_frame, p.base_frame, base_pose(self.world, self._base_id)),
        )))
