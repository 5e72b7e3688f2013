"""What differs between the ALOHA tasks, in one table: models, objects, their start poses, reward.

Everything else (the arms, the 14-D command, the start pose, 50 Hz control, the camera) is the
same for both, so one simulator class runs either (:class:`acorn.sim.AlohaSim` with
``SimConfig.task``) and one expert planner scripts either (:mod:`acorn.expert`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Final, Protocol

import mujoco
import numpy as np

from acorn.errors import ConfigError
from acorn.sim.constants import (
    CUBE_JOINT,
    INSERTION_JOINT_MODEL_XML,
    INSERTION_MOCAP_MODEL_XML,
    JOINT_MODEL_XML,
    MOCAP_MODEL_XML,
    PEG_JOINT,
    SOCKET_JOINT,
    sample_cube_pose,
    sample_insertion_pose,
)
from acorn.sim.reward import ContactGeoms, InsertionGeoms
from acorn.task import DEFAULT_TASK, TASK_NAMES


class ContactReward(Protocol):
    """A task's reward: the stage (0-4) of the contacts currently in ``data``."""

    def __call__(self, data: mujoco.MjData) -> int: ...


@dataclass(frozen=True)
class ObjectSlots:
    """The qpos slice of each of a task's objects (7 each: position [m], wxyz quaternion)."""

    slices: tuple[slice, ...]

    def place(self, qpos: np.ndarray, object_pose: np.ndarray) -> None:
        """Write ``object_pose`` (7 per object, in order) into ``qpos``."""
        for index, part in enumerate(self.slices):
            qpos[part] = object_pose[7 * index : 7 * index + 7]

    def pose(self, qpos: np.ndarray) -> np.ndarray:
        """The objects' poses in ``qpos``, 7 each (a copy)."""
        return np.concatenate([qpos[part] for part in self.slices]).astype(np.float64)


@dataclass(frozen=True)
class TaskSpec:
    """One ALOHA task.

    Attributes:
        name: the name every option and bag uses (one of ``acorn.task.TASK_NAMES``).
        joint_model_xml: gym-aloha's joint-position model (what the sim steps).
        mocap_model_xml: gym-aloha's end-effector model (what the scripted expert drives).
        object_joints: free joints of the task's objects; their 7-D poses (xyz [m], wxyz),
            concatenated in this order, are the privileged object state.
        sample_object_pose: seed -> ``(7 * len(object_joints),)`` start poses, as gym-aloha samples.
        reward: model -> the task's contact reward.
    """

    name: str
    joint_model_xml: Path
    mocap_model_xml: Path
    object_joints: tuple[str, ...]
    sample_object_pose: Callable[[int], np.ndarray]
    reward: Callable[[mujoco.MjModel], ContactReward]

    @property
    def object_pose_size(self) -> int:
        """Length of the privileged object state (7 per object)."""
        return 7 * len(self.object_joints)

    def object_qpos(self, model: mujoco.MjModel) -> ObjectSlots:
        """Where each object's free joint sits in ``model``'s qpos, in ``object_joints`` order."""
        slices = []
        for name in self.object_joints:
            joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if joint < 0:
                raise ConfigError(f"model has no joint {name!r}; is this gym-aloha's {self.name} MJCF?")
            start = int(model.jnt_qposadr[joint])
            slices.append(slice(start, start + 7))
        return ObjectSlots(tuple(slices))


TASKS: Final[dict[str, TaskSpec]] = {
    "transfer_cube": TaskSpec(
        "transfer_cube", JOINT_MODEL_XML, MOCAP_MODEL_XML, (CUBE_JOINT,), sample_cube_pose, ContactGeoms.from_model
    ),
    "insertion": TaskSpec(
        "insertion", INSERTION_JOINT_MODEL_XML, INSERTION_MOCAP_MODEL_XML, (PEG_JOINT, SOCKET_JOINT),
        sample_insertion_pose, InsertionGeoms.from_model,
    ),
}


def task_spec(name: str = DEFAULT_TASK) -> TaskSpec:
    """The task called ``name``; ConfigError naming the known tasks otherwise."""
    try:
        return TASKS[name]
    except (KeyError, TypeError):
        raise ConfigError(f"unknown task {name!r}; the tasks are {', '.join(TASK_NAMES)}") from None


def sample_object_pose(task: str, seed: int) -> np.ndarray:
    """The start poses of ``task``'s objects for an episode seed (see ``TaskSpec.sample_object_pose``)."""
    return task_spec(task).sample_object_pose(seed)
