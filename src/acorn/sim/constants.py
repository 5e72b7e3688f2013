"""Fixed facts of the ALOHA transfer-cube and insertion tasks, copied from gym-aloha (0.1.5) and its MJCFs.

gym-aloha is used for its assets only; the numbers below are restated here so that the hot
path never imports dm_control. ``tests/sim/test_constants.py`` checks each one against the
installed gym-aloha and the compiled model, so a drift is caught rather than silently copied.
"""

from __future__ import annotations

from pathlib import Path
from typing import Final

import gym_aloha
import numpy as np

from acorn.errors import ConfigError
from acorn.task import ACTION_DIM as ACTION_DIM  # re-exported: the sim module names every fact
from acorn.task import JOINT_NAMES as JOINT_NAMES

#: Folder holding gym-aloha's MJCF files and meshes.
ASSETS_DIR: Final[Path] = Path(gym_aloha.__file__).resolve().parent / "assets"
#: Joint-position model (14-D command interface, position actuators on every joint).
JOINT_MODEL_XML: Final[Path] = ASSETS_DIR / "bimanual_viperx_transfer_cube.xml"
#: Mocap model (grippers welded to two mocap bodies; only the fingers have actuators).
MOCAP_MODEL_XML: Final[Path] = ASSETS_DIR / "bimanual_viperx_end_effector_transfer_cube.xml"
#: The insertion task's joint-position and mocap models (the same arms; a peg and a socket).
INSERTION_JOINT_MODEL_XML: Final[Path] = ASSETS_DIR / "bimanual_viperx_insertion.xml"
INSERTION_MOCAP_MODEL_XML: Final[Path] = ASSETS_DIR / "bimanual_viperx_end_effector_insertion.xml"

#: Control period [s] (50 Hz). The model's own timestep (0.002 s) gives 10 substeps.
DT: Final[float] = 0.02
#: The same period in nanoseconds, exact: stamps of consecutive control steps differ by this.
DT_NS: Final[int] = 20_000_000

#: Indices of the two normalised gripper entries in a 14-D vector.
GRIPPER_INDICES: Final[tuple[int, int]] = (6, 13)
#: Indices of the twelve arm-joint entries in a 14-D vector.
ARM_INDICES: Final[tuple[int, ...]] = tuple(i for i in range(ACTION_DIM) if i not in GRIPPER_INDICES)

#: The original task's start pose: 16 raw qpos of the two arms (6 joints + 2 finger slides each,
#: fingers in [m]). gym-aloha also writes it to ``ctrl`` at reset.
START_ARM_POSE: Final[np.ndarray] = np.array(
    [0, -0.96, 1.16, 0, -0.3, 0, 0.02239, -0.02239, 0, -0.96, 1.16, 0, -0.3, 0, 0.02239, -0.02239],
    dtype=np.float64,
)
START_ARM_POSE.flags.writeable = False

#: Model joint ranges [rad] of the six arm joints (waist, shoulder, elbow, forearm_roll,
#: wrist_angle, wrist_rotate), identical for both arms and equal to the actuators' ctrlrange.
ARM_JOINT_RANGES: Final[np.ndarray] = np.array(
    [
        [-3.14158, 3.14158],
        [-1.85005, 1.25664],
        [-1.76278, 1.6057],
        [-3.14158, 3.14158],
        [-1.8675, 2.23402],
        [-3.14158, 3.14158],
    ],
    dtype=np.float64,
)
ARM_JOINT_RANGES.flags.writeable = False

#: Accepted range of a normalised gripper command. The finger actuators clamp their target to
#: ctrlrange [0.021, 0.057] m, i.e. normalised [0.065, 0.975], so anything outside [0, 1] acts
#: like the nearest end. The check only refuses nonsense (a value in the wrong units, a huge
#: number) and leaves room for the paper's evaluation noise (HEAVY: sigma 0.08; a 4-sigma
#: excursion from 1.0 is 1.32).
GRIPPER_COMMAND_RANGE: Final[tuple[float, float]] = (-0.5, 1.5)

# Puppet finger slide positions [m] (qpos of a left_finger joint) for normalised 0 and 1.
PUPPET_GRIPPER_POSITION_OPEN: Final[float] = 0.05800
PUPPET_GRIPPER_POSITION_CLOSE: Final[float] = 0.01844

#: Geom names the contact reward looks at.
CUBE_GEOM: Final[str] = "red_box"
TABLE_GEOM: Final[str] = "table"
LEFT_FINGER_GEOM: Final[str] = "vx300s_left/10_left_gripper_finger"
RIGHT_FINGER_GEOM: Final[str] = "vx300s_right/10_right_gripper_finger"
#: Free joint of the cube (qpos slice 16:23: xyz [m] + wxyz quaternion).
CUBE_JOINT: Final[str] = "red_box_joint"
#: Bodies whose world positions are reported as the end-effector positions (the wrist_rotate
#: frame of each arm, which is also the frame the mocap welds of the expert model hold).
EE_BODIES: Final[tuple[str, str]] = ("vx300s_left/gripper_link", "vx300s_right/gripper_link")

#: Insertion geoms: the peg, the socket's four walls, the pin inside the socket (touching it is
#: the insertion), as gym-aloha's ``InsertionTask.get_reward`` names them.
PEG_GEOM: Final[str] = "red_peg"
SOCKET_GEOMS: Final[tuple[str, ...]] = ("socket-1", "socket-2", "socket-3", "socket-4")
PIN_GEOM: Final[str] = "pin"
#: Free joints of the insertion objects, in the order their poses are reported (peg, socket).
PEG_JOINT: Final[str] = "red_peg_joint"
SOCKET_JOINT: Final[str] = "blue_socket_joint"

#: Cube sampling box [m] of the original task (gym_aloha.utils.sample_box_pose).
CUBE_X_RANGE: Final[tuple[float, float]] = (0.0, 0.2)
CUBE_Y_RANGE: Final[tuple[float, float]] = (0.4, 0.6)
CUBE_Z: Final[float] = 0.05
#: Peg and socket sampling boxes [m] (gym_aloha.utils.sample_insertion_pose); both at z = CUBE_Z.
PEG_X_RANGE: Final[tuple[float, float]] = (0.1, 0.2)
SOCKET_X_RANGE: Final[tuple[float, float]] = (-0.2, -0.1)
OBJECT_Y_RANGE: Final[tuple[float, float]] = (0.4, 0.6)


def normalize_gripper_position(position: np.ndarray | float) -> np.ndarray | float:
    """Finger slide position [m] -> normalised gripper value (0 closed, 1 open)."""
    return (position - PUPPET_GRIPPER_POSITION_CLOSE) / (
        PUPPET_GRIPPER_POSITION_OPEN - PUPPET_GRIPPER_POSITION_CLOSE
    )


def unnormalize_gripper_position(value: np.ndarray | float) -> np.ndarray | float:
    """Normalised gripper value -> finger slide position [m] (as gym-aloha's before_step)."""
    return value * (PUPPET_GRIPPER_POSITION_OPEN - PUPPET_GRIPPER_POSITION_CLOSE) + (
        PUPPET_GRIPPER_POSITION_CLOSE
    )


def joint_vector(qpos: np.ndarray) -> np.ndarray:
    """The two arms' 16 raw qpos (6 joints + 2 finger slides each) -> the 14-D vector in
    JOINT_NAMES order, each gripper its left finger's normalised position."""
    return np.concatenate(
        [qpos[0:6], [normalize_gripper_position(qpos[6])], qpos[8:14], [normalize_gripper_position(qpos[14])]]
    )


def normalize_gripper_velocity(velocity: np.ndarray | float) -> np.ndarray | float:
    """Finger slide velocity [m/s] -> normalised gripper velocity [1/s]."""
    return velocity / (PUPPET_GRIPPER_POSITION_OPEN - PUPPET_GRIPPER_POSITION_CLOSE)


#: Seeds accepted by numpy's RandomState (and so by the episode seeding).
MAX_SEED: Final[int] = 2**32 - 1


def check_seed(seed: object) -> None:
    """Raise ConfigError unless ``seed`` is an int in [0, 2**32 - 1]."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ConfigError(f"episode seed must be an int, got {seed!r} ({type(seed).__name__})")
    if not 0 <= int(seed) <= MAX_SEED:
        raise ConfigError(f"episode seed must be in [0, {MAX_SEED}], got {seed}")


def sample_cube_pose(seed: int) -> np.ndarray:
    """The cube's start pose for an episode seed, exactly as gym-aloha's ``sample_box_pose``.

    Returns:
        ``(7,)`` float64: position [m] (x in [0, 0.2], y in [0.4, 0.6], z = 0.05) and the
        identity quaternion (w, x, y, z).
    """
    check_seed(seed)
    rng = np.random.RandomState(seed)
    ranges = np.array([CUBE_X_RANGE, CUBE_Y_RANGE, (CUBE_Z, CUBE_Z)])  # (3, 2)
    position = rng.uniform(ranges[:, 0], ranges[:, 1])  # (3,)
    return np.concatenate([position, [1.0, 0.0, 0.0, 0.0]])


def sample_insertion_pose(seed: int) -> np.ndarray:
    """Peg and socket start poses for an episode seed, exactly as gym-aloha's ``sample_insertion_pose``.

    Returns:
        ``(14,)`` float64: the peg's position [m] (x in [0.1, 0.2], y in [0.4, 0.6], z = 0.05)
        and identity wxyz quaternion, then the socket's (x in [-0.2, -0.1]); one RandomState
        draws both, peg first.
    """
    check_seed(seed)
    rng = np.random.RandomState(seed)
    identity = [1.0, 0.0, 0.0, 0.0]
    poses = []
    for x_range in (PEG_X_RANGE, SOCKET_X_RANGE):
        ranges = np.array([x_range, OBJECT_Y_RANGE, (CUBE_Z, CUBE_Z)])  # (3, 2)
        poses.append(np.concatenate([rng.uniform(ranges[:, 0], ranges[:, 1]), identity]))
    return np.concatenate(poses)


def step_of(stamp_ns: int, start_ns: int) -> int:
    """The control step of a message stamped ``stamp_ns`` in an episode or run whose step 0 is
    stamped ``start_ns``: the nearest multiple of DT_NS (robot clocks do not stamp exactly)."""
    return int(round((stamp_ns - start_ns) / DT_NS))
