"""ALOHA bimanual ViperX tasks (transfer cube, insertion) on the plain ``mujoco`` API (no dm_control).

The physics is stepped exactly as gym-aloha's dm_control environment steps it, so the same
seed and commands give the same trajectory as ``gym.make("gym_aloha/AlohaTransferCube-v0")``
or ``AlohaInsertion-v0`` (tests/sim/test_aloha_sim.py compares them): the command is written to ``ctrl``, then
each of the 10 substeps runs ``mj_step2`` (actuation, constraint solve, integration) followed by
``mj_step1`` (positions, velocities, collision), which is dm_control's "legacy" step. After a
control step every position-dependent quantity (contacts for the reward, body positions for
the end effectors, the rendered scene) therefore matches the new state.
"""

from __future__ import annotations

import atexit
import weakref
from dataclasses import dataclass

import mujoco
import numpy as np

from acorn.errors import SimError
from acorn.sim.commands import command_to_ctrl, validate_command
from acorn.sim.config import SimConfig
from acorn.sim.constants import (
    DT,
    EE_BODIES,
    START_ARM_POSE,
    joint_vector,
    normalize_gripper_velocity,
)
from acorn.sim.frames import TOP_CAMERA, FrameState, make_renderer
from acorn.sim.reward import MAX_REWARD
from acorn.sim.tasks import task_spec


@dataclass(frozen=True)
class Observation:
    """What the sim shows after a reset or a step.

    Attributes:
        qpos: ``(14,)`` arm joint positions [rad] and normalised gripper positions (0 closed,
            1 open), in ``JOINT_NAMES`` order.
        qvel: ``(14,)`` joint velocities [rad/s] and normalised gripper velocities [1/s].
        image: ``(H, W, 3)`` uint8 RGB top-camera frame, or None when rendering is off or the
            step is not one of the rendered ones (``SimConfig.image_period``).
        ee_positions: ``(2, 3)`` world positions [m] of the [left, right] ``gripper_link``
            bodies (the wrist_rotate joint frame that the mocap welds of the expert model hold;
            the fingertips are about 0.1 m further along the gripper's x axis).
        step: control steps taken in this episode (0 right after reset).
        object_pose: the task's objects' poses, 7 each (position [m], wxyz quaternion): ``(7,)``
            the cube, or ``(14,)`` the peg then the socket (privileged state, for the expert and
            tests only; a policy must not read it).
    """

    qpos: np.ndarray
    qvel: np.ndarray
    image: np.ndarray | None
    ee_positions: np.ndarray
    step: int
    object_pose: np.ndarray


@dataclass(frozen=True)
class StepResult:
    """Outcome of one control step: the new observation and the contact reward stage (0-4)."""

    observation: Observation
    reward: int
    done: bool
    success: bool


def _close_at_exit(sim: weakref.ref[AlohaSim]) -> None:
    alive = sim()
    if alive is not None:
        alive.close()


class AlohaSim:
    """One ALOHA environment of ``config.task``: ``reset(seed)``, then ``step(action)`` until ``done``.

    Not thread-safe; one instance owns one ``MjData`` and (when rendering) one GL context.
    """

    max_reward: int = MAX_REWARD

    def __init__(self, config: SimConfig | None = None) -> None:
        self.config = config if config is not None else SimConfig()
        self.task = task_spec(self.config.task)
        self.model = mujoco.MjModel.from_xml_path(str(self.task.joint_model_xml))
        self.data = mujoco.MjData(self.model)
        self.n_substeps = int(round(DT / self.model.opt.timestep))
        if self.model.nu != 16 or self.n_substeps < 1:
            raise SimError(
                f"unexpected model {self.task.joint_model_xml}: nu={self.model.nu}, timestep={self.model.opt.timestep}"
            )
        self._reward = self.task.reward(self.model)
        self._ee_body_ids = np.array(
            [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name) for name in EE_BODIES]
        )
        self._object_qpos = self.task.object_qpos(self.model)
        self._renderer: mujoco.Renderer | None = None
        self._step = 0
        self._done = True
        self._seed: int | None = None

    # -- episode ---------------------------------------------------------------------------

    @property
    def episode_step(self) -> int:
        """Control steps taken in the current episode."""
        return self._step

    @property
    def seed(self) -> int | None:
        """Seed of the current episode (None before the first reset)."""
        return self._seed

    @property
    def done(self) -> bool:
        """Whether the current episode has ended (True before the first reset)."""
        return self._done

    def reset(self, seed: int, *, render: bool = True) -> Observation:
        """Start an episode: the original start pose, the objects where ``seed`` puts them.

        ``render=False`` leaves the observation's frame to the caller (:meth:`frame_state`)."""
        object_pose = self.task.sample_object_pose(seed)  # validates the seed
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:16] = START_ARM_POSE
        self.data.ctrl[:] = START_ARM_POSE
        self._object_qpos.place(self.data.qpos, object_pose)
        # mj_forward makes every derived quantity consistent with qpos (dm_control's reset does
        # the same); the first mj_step2 then continues from here.
        mujoco.mj_forward(self.model, self.data)
        self._seed = int(seed)
        self._step = 0
        self._done = False
        return self._observe(render)

    def step(self, action: np.ndarray, *, render: bool = True) -> StepResult:
        """Advance one control step (DT = 0.02 s) towards the 14-D joint command ``action``;
        ``render=False`` as for :meth:`reset`.

        Raises:
            SimError: before the first reset, after the episode ended, or for a command that
                ``validate_command`` refuses (callers that must not fail validate first and
                hold their last valid command).
        """
        if self._done:
            raise SimError("episode is over (or never started): call reset(seed) first")
        reason = validate_command(action)
        if reason is not None:
            raise SimError(f"refused command: {reason}")
        command_to_ctrl(np.asarray(action, dtype=np.float64), self.data.ctrl)
        for _ in range(self.n_substeps):
            mujoco.mj_step2(self.model, self.data)
            mujoco.mj_step1(self.model, self.data)
        self._step += 1
        reward = self._reward(self.data)
        success = reward == MAX_REWARD
        self._done = (success and self.config.end_on_success) or self._step >= self.config.max_steps
        return StepResult(self._observe(render), reward, self._done, success)

    def reward(self) -> int:
        """Contact reward stage of the current state."""
        return self._reward(self.data)

    # -- observation -----------------------------------------------------------------------

    def frame_state(self) -> FrameState:
        """A copy of what the current state's frame shows, for a :class:`~acorn.sim.frames.FrameThread`."""
        return FrameState.of(self.data)

    def _observe(self, render: bool = True) -> Observation:
        qpos = self.data.qpos
        qvel = self.data.qvel
        joint_qpos = joint_vector(qpos)  # (14,)
        joint_qvel = np.concatenate(
            [qvel[0:6], [normalize_gripper_velocity(qvel[6])], qvel[8:14], [normalize_gripper_velocity(qvel[14])]]
        )  # (14,)
        return Observation(
            qpos=joint_qpos,
            qvel=joint_qvel,
            image=self.render() if render and self.renders_step(self._step) else None,
            ee_positions=self.data.xpos[self._ee_body_ids].copy(),  # (2, 3)
            step=self._step,
            object_pose=self._object_qpos.pose(qpos),
        )

    def renders_step(self, step: int) -> bool:
        """Whether the observation of episode step ``step`` carries a camera frame."""
        return self.config.render_images and step % self.config.image_period == 0

    def render(self) -> np.ndarray:
        """``(H, W, 3)`` uint8 RGB frame of the top camera for the current state."""
        renderer = self._renderer if self._renderer is not None else self._make_renderer()
        renderer.update_scene(self.data, camera=TOP_CAMERA)
        return np.asarray(renderer.render())

    def _make_renderer(self) -> mujoco.Renderer:
        renderer = make_renderer(self.model, self.config)
        self._renderer = renderer
        # Registered after the renderer made its GL context, so this runs before the
        # eglTerminate that mujoco.egl registers then (atexit is last-in, first-out): a renderer
        # left to __del__ at exit finds EGL gone and prints "Exception ignored ...".
        atexit.register(_close_at_exit, weakref.ref(self))
        return renderer

    def close(self) -> None:
        """Release the renderer's GL context (the sim cannot render afterwards until re-made)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> AlohaSim:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
