"""End-effector waypoints of the scripted experts (the original ACT ``PickAndTransferPolicy`` and
``InsertionPolicy``).

Times are control steps (of DT = 0.02 s); positions are the grippers' tool-centre points [m]
in the world frame (13.47 cm ahead of gripper_link, see :mod:`acorn.expert.mocap`);
orientations are wxyz quaternions of the gripper frames. The original script gave right-arm
orientations relative to a mocap frame that its weld turned by 180 degrees about z; here a
mocap orientation is the gripper's own, so those are written as ``rotation * RIGHT_REST_QUAT``.
The first waypoint of each arm is its actual start pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from acorn.task import EPISODE_STEPS

#: Where the right gripper hands the cube over [m] (original: meet_xyz).
MEET_XYZ = np.array([0.0, 0.5, 0.25])
#: Where the two arms bring the socket and the peg together [m] (original insertion meet_xyz),
#: and how much higher the right arm holds the peg [m]. The original's lift_right, 7.15 mm, left
#: the carried peg 7-9 mm below the socket's axis here and the replay succeeded on 6 of seeds
#: 0-9 (the peg stalls on the socket's lower wall, reward 3); 9 mm: 26/30, 12, 16 and 20 mm:
#: 20/20, 20/20, 30/30; 14 mm: 100/100 over seeds 0-99 (``python -m acorn.expert.evaluate
#: --task insertion``; the lift sweep was a throw-away script that set this constant).
INSERTION_MEET_XYZ = np.array([0.0, 0.5, 0.15])
INSERTION_LIFT_RIGHT = 0.014
#: Gripper orientations with the gripper level, pointing at the other arm (wxyz).
LEFT_REST_QUAT = np.array([1.0, 0.0, 0.0, 0.0])
RIGHT_REST_QUAT = np.array([0.0, 0.0, 0.0, 1.0])  # 180 degrees about z


@dataclass(frozen=True)
class Waypoint:
    """A pose the gripper reaches at step ``t``: position [m], wxyz quaternion, gripper (0-1)."""

    t: int
    xyz: np.ndarray
    quat: np.ndarray
    gripper: float


def axis_angle_quat(axis: tuple[float, float, float], degrees: float) -> np.ndarray:
    """wxyz quaternion of a rotation by ``degrees`` about ``axis``."""
    quat = np.zeros(4)
    mujoco.mju_axisAngle2Quat(quat, np.asarray(axis, dtype=np.float64), np.deg2rad(degrees))
    return quat


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` of wxyz quaternions (apply b, then a)."""
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, a, b)
    return out


def transfer_waypoints(
    cube_xyz: np.ndarray,
    left_start: tuple[np.ndarray, np.ndarray],
    right_start: tuple[np.ndarray, np.ndarray],
) -> tuple[list[Waypoint], list[Waypoint]]:
    """Left and right waypoint lists for a cube at ``cube_xyz`` [m].

    Args:
        cube_xyz: ``(3,)`` cube centre at the start of the episode [m].
        left_start, right_start: each TCP's start ``(xyz (3,), wxyz quat (4,))``.

    The right arm opens while approaching, goes down around the cube, closes, lifts it to the
    meeting point; the left arm opens, comes in with its gripper rolled 90 degrees, closes
    around the cube, and the right opens and moves away; both then hold still.
    """
    left_xyz, left_quat = left_start
    right_xyz, right_quat = right_start
    # The right gripper pitched 60 degrees down: -60 degrees about the world y axis, as the
    # original applied to a mocap frame whose weld carried the right arm's rest orientation.
    pick_quat = quat_mul(axis_angle_quat((0.0, 1.0, 0.0), -60.0), RIGHT_REST_QUAT)
    # The left gripper rolled 90 degrees about the world x axis to grasp the held cube from the side.
    meet_left_quat = axis_angle_quat((1.0, 0.0, 0.0), 90.0)

    def wp(t: int, xyz: np.ndarray, quat: np.ndarray, gripper: float) -> Waypoint:
        return Waypoint(t, np.asarray(xyz, dtype=np.float64), np.asarray(quat, dtype=np.float64), gripper)

    left = [
        wp(0, left_xyz, left_quat, 0.0),  # sleep
        wp(100, MEET_XYZ + [-0.1, 0.0, -0.02], meet_left_quat, 1.0),  # approach the meeting point
        wp(260, MEET_XYZ + [0.02, 0.0, -0.02], meet_left_quat, 1.0),  # move to the meeting point
        wp(310, MEET_XYZ + [0.02, 0.0, -0.02], meet_left_quat, 0.0),  # close the gripper
        wp(360, MEET_XYZ + [-0.1, 0.0, -0.02], LEFT_REST_QUAT, 0.0),  # move left
        wp(EPISODE_STEPS, MEET_XYZ + [-0.1, 0.0, -0.02], LEFT_REST_QUAT, 0.0),  # stay
    ]
    right = [
        wp(0, right_xyz, right_quat, 0.0),  # sleep
        wp(90, cube_xyz + [0.0, 0.0, 0.08], pick_quat, 1.0),  # approach the cube
        wp(130, cube_xyz + [0.0, 0.0, -0.015], pick_quat, 1.0),  # go down
        wp(170, cube_xyz + [0.0, 0.0, -0.015], pick_quat, 0.0),  # close the gripper
        wp(200, MEET_XYZ + [0.05, 0.0, 0.0], pick_quat, 0.0),  # approach the meeting point
        wp(220, MEET_XYZ, pick_quat, 0.0),  # move to the meeting point
        wp(310, MEET_XYZ, pick_quat, 1.0),  # open the gripper
        wp(360, MEET_XYZ + [0.1, 0.0, 0.0], pick_quat, 1.0),  # move to the right
        wp(EPISODE_STEPS, MEET_XYZ + [0.1, 0.0, 0.0], pick_quat, 1.0),  # stay
    ]
    return left, right


def insertion_waypoints(
    peg_xyz: np.ndarray,
    socket_xyz: np.ndarray,
    left_start: tuple[np.ndarray, np.ndarray],
    right_start: tuple[np.ndarray, np.ndarray],
) -> tuple[list[Waypoint], list[Waypoint]]:
    """Left and right waypoint lists for a peg at ``peg_xyz`` and a socket at ``socket_xyz`` [m].

    Both arms open while approaching from above with their grippers pitched 60 degrees down,
    go down around their object (left: the socket, right: the peg), close, lift and carry them
    to the meeting point, then move 5 cm closer each, pushing the peg into the socket.
    """
    left_xyz, left_quat = left_start
    right_xyz, right_quat = right_start
    # The original turned each arm's mocap frame by -60 (right) / +60 (left) degrees about y;
    # the right mocap frame carried the right gripper's 180 degree rest turn (see transfer).
    right_pick = quat_mul(axis_angle_quat((0.0, 1.0, 0.0), -60.0), RIGHT_REST_QUAT)
    left_pick = quat_mul(axis_angle_quat((0.0, 1.0, 0.0), 60.0), LEFT_REST_QUAT)
    meet = INSERTION_MEET_XYZ
    lift = INSERTION_LIFT_RIGHT

    def wp(t: int, xyz: np.ndarray, quat: np.ndarray, gripper: float) -> Waypoint:
        return Waypoint(t, np.asarray(xyz, dtype=np.float64), np.asarray(quat, dtype=np.float64), gripper)

    def arm(start: tuple[np.ndarray, np.ndarray], target: np.ndarray, quat: np.ndarray,
            approach: np.ndarray, insert: np.ndarray) -> list[Waypoint]:
        return [
            wp(0, start[0], start[1], 0.0),  # sleep
            wp(120, target + [0.0, 0.0, 0.08], quat, 1.0),  # approach the object
            wp(170, target + [0.0, 0.0, -0.03], quat, 1.0),  # go down
            wp(220, target + [0.0, 0.0, -0.03], quat, 0.0),  # close the gripper
            wp(285, approach, quat, 0.0),  # approach the meeting point
            wp(340, insert, quat, 0.0),  # insertion
            wp(EPISODE_STEPS, insert, quat, 0.0),  # stay
        ]

    left = arm((left_xyz, left_quat), socket_xyz, left_pick, meet + [-0.1, 0.0, 0.0], meet + [-0.05, 0.0, 0.0])
    right = arm((right_xyz, right_quat), peg_xyz, right_pick, meet + [0.1, 0.0, lift], meet + [0.05, 0.0, lift])
    return left, right


def interpolate(waypoints: list[Waypoint], t: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Pose and gripper at step ``t``: linear in position and gripper, normalised-linear in quat.

    Before the first waypoint the first is held; after the last, the last.
    """
    if t <= waypoints[0].t:
        first = waypoints[0]
        return first.xyz.copy(), first.quat.copy(), first.gripper
    for before, after in zip(waypoints, waypoints[1:], strict=False):
        if t <= after.t:
            fraction = (t - before.t) / (after.t - before.t)
            xyz = before.xyz + fraction * (after.xyz - before.xyz)
            quat_after = after.quat if np.dot(before.quat, after.quat) >= 0 else -after.quat
            quat = before.quat + fraction * (quat_after - before.quat)
            gripper = before.gripper + fraction * (after.gripper - before.gripper)
            return xyz, quat / np.linalg.norm(quat), float(gripper)
    last = waypoints[-1]
    return last.xyz.copy(), last.quat.copy(), last.gripper
