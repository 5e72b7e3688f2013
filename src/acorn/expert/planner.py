"""Planning one scripted demonstration: mocap pass -> 14-D joint-position commands.

``plan_episode(seed, task=...)`` is a pure function of the seed and task (no rendering, no global
state): it samples the objects' poses as the joint sim's ``reset(seed)`` does, drives the task's
mocap model through the task's waypoints, and records per control step the joint command that
the joint-position sim (:class:`acorn.sim.AlohaSim`) replays.

Recorded command for step t: the mocap model's arm joints *after* its step t (so the joint
sim's position servos aim where the scripted arm went during that step; the original ACT
recorder used the joints before the step, one step behind), and the commanded normalised
gripper values of step t (not the measured finger positions, which lag and stall on the cube).
Arm joints are clipped into the model's joint ranges (the soft joint limits let a welded arm
overshoot by a few mrad); ``clipped_entries`` counts how often.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from acorn.errors import ConfigError
from acorn.expert.mocap import GripperPose, MocapAloha
from acorn.expert.waypoints import Waypoint, insertion_waypoints, interpolate, transfer_waypoints
from acorn.sim.commands import command_limits
from acorn.sim.constants import GRIPPER_INDICES
from acorn.sim.tasks import sample_object_pose, task_spec
from acorn.task import DEFAULT_TASK, EPISODE_STEPS


@dataclass(frozen=True)
class ExpertPlan:
    """One planned demonstration.

    Attributes:
        task: the task the plan is for.
        object_pose: the objects' start poses (7 each: xyz [m], wxyz) the plan is for.
        actions: ``(T, 14)`` joint-position command per control step (JOINT_NAMES order).
        mocap_joint_positions: ``(T + 1, 14)`` joints of the mocap pass (grippers measured,
            normalised), from the start state on; what the joint-sim replay should follow.
        tcp_targets: ``(T, 2, 3)`` scripted [left, right] TCP positions [m] per step.
        tcp_positions: ``(T, 2, 3)`` TCP positions [m] the mocap pass reached per step.
        clipped_entries: arm-joint command entries clipped into the joint ranges.
    """

    task: str
    object_pose: np.ndarray
    actions: np.ndarray
    mocap_joint_positions: np.ndarray
    tcp_targets: np.ndarray
    tcp_positions: np.ndarray
    clipped_entries: int

    @property
    def tracking_error(self) -> np.ndarray:
        """``(T, 2)`` distance [m] between reached and scripted TCP positions."""
        return np.asarray(np.linalg.norm(self.tcp_positions - self.tcp_targets, axis=-1))


def task_waypoints(
    task: str, object_pose: np.ndarray, left_start: GripperPose, right_start: GripperPose
) -> tuple[list[Waypoint], list[Waypoint]]:
    """The task's scripted [left, right] waypoints for objects starting at ``object_pose``."""
    starts = (left_start.xyz, left_start.quat), (right_start.xyz, right_start.quat)
    if task == "insertion":
        return insertion_waypoints(object_pose[0:3], object_pose[7:10], *starts)
    return transfer_waypoints(object_pose[:3], *starts)


def plan_from_object_pose(
    object_pose: np.ndarray, steps: int = EPISODE_STEPS, *, task: str = DEFAULT_TASK
) -> ExpertPlan:
    """Plan ``task`` for objects starting at ``object_pose`` (7 per object) over ``steps`` steps."""
    spec = task_spec(task)
    object_pose = np.array(object_pose, dtype=np.float64)
    if object_pose.shape != (spec.object_pose_size,):
        raise ConfigError(
            f"{task} plans from {spec.object_pose_size} object-pose values, got shape {object_pose.shape}"
        )
    mocap = MocapAloha(task)
    left_start, right_start = mocap.reset(object_pose)
    left_waypoints, right_waypoints = task_waypoints(task, object_pose, left_start, right_start)
    joints = [mocap.joint_positions()]
    grippers = np.zeros((steps, 2))
    targets = np.zeros((steps, 2, 3))
    reached = np.zeros((steps, 2, 3))
    for t in range(steps):
        left_xyz, left_quat, left_gripper = interpolate(left_waypoints, t)
        right_xyz, right_quat, right_gripper = interpolate(right_waypoints, t)
        mocap.step((GripperPose(left_xyz, left_quat), GripperPose(right_xyz, right_quat)), (left_gripper, right_gripper))
        joints.append(mocap.joint_positions())
        grippers[t] = left_gripper, right_gripper
        targets[t] = left_xyz, right_xyz
        left_tcp, right_tcp = mocap.tcp_poses()
        reached[t] = left_tcp.xyz, right_tcp.xyz
    mocap_joints = np.stack(joints)  # (T + 1, 14)
    actions = mocap_joints[1:].copy()  # (T, 14)
    actions[:, list(GRIPPER_INDICES)] = grippers
    limits = command_limits()  # (14, 2)
    clipped = np.clip(actions, limits[:, 0], limits[:, 1])
    clipped_entries = int(np.count_nonzero(clipped != actions))
    return ExpertPlan(task, object_pose, clipped, mocap_joints, targets, reached, clipped_entries)


def plan_episode(seed: int, steps: int = EPISODE_STEPS, *, task: str = DEFAULT_TASK) -> ExpertPlan:
    """Plan the demonstration of ``task``'s episode ``seed`` (objects where the seed puts them).

    Deterministic: the same seed always gives bit-identical commands. The last few plans are
    cached, so their arrays are read-only.

    Raises:
        ConfigError: for a seed numpy cannot use, a non-positive ``steps`` or an unknown task.
    """
    sample_object_pose(task, seed)  # raises ConfigError for a bad seed or task
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps < 1:
        raise ConfigError(f"plan steps must be a positive int, got {steps!r}")
    return _cached_plan(int(seed), int(steps), task)


@functools.lru_cache(maxsize=8)
def _cached_plan(seed: int, steps: int, task: str) -> ExpertPlan:
    plan = plan_from_object_pose(sample_object_pose(task, seed), steps, task=task)
    for array in (plan.object_pose, plan.actions, plan.mocap_joint_positions, plan.tcp_targets, plan.tcp_positions):
        array.flags.writeable = False
    return plan
