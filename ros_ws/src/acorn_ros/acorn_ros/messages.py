"""Conversions between ROS messages and the plain values the ``acorn`` core works with.

The stack's own messages are ``acorn_interfaces`` types; the core's payloads (``acorn.payloads``)
read their fields as key/values (``acorn.interfaces.to_values``). Bags recorded before that
package hold the same key/values in a diagnostic_msgs/DiagnosticArray of one status, which
:func:`read_key_values` still reads.
"""

from __future__ import annotations

import array
import importlib
from collections.abc import Callable, Mapping, Sequence
from typing import Any, TypeVar

import numpy as np
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Pose, PoseArray
from sensor_msgs.msg import Image, JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from acorn import interfaces
from acorn.cdr import joint_state_codec
from acorn.errors import CdrError
from acorn.sim.constants import (
    DT_NS,  # one control period [ns], exact
    JOINT_NAMES,
)

#: CDR of the stack's JointStates (the 14 ALOHA joints in their order): the hot topics are
#: published as these bytes and read from them (``raw=True``), :mod:`acorn.cdr` says why.
JOINTS = joint_state_codec(tuple(JOINT_NAMES))  # the one codec of that order (the noise node's echo finds it too)
NANOSECONDS_PER_SECOND = 1_000_000_000
T = TypeVar("T")


def message_class(msgtype: str) -> type:
    """The Python class of a ROS message type named as in bags and ``ros2 topic``
    (``package/msg/Name``), imported from its package; a clear error if it is not installed."""
    package, kind, name = (msgtype.split("/") + ["", ""])[:3]
    if kind != "msg" or not package or not name:
        raise ValueError(f"{msgtype!r} is not a message type name: expected package/msg/Name")
    try:
        found = getattr(importlib.import_module(f"{package}.msg"), name)
    except (ImportError, AttributeError) as error:
        raise ValueError(f"message type {msgtype} is not installed here ({error}): install its package "
                         "or source the workspace that builds it") from None
    if not isinstance(found, type):
        raise ValueError(f"{msgtype} names {found!r}, not a message class")
    return found


def read_or_warn(logger: Any, read: Callable[[bytes], T], data: bytes, what: str) -> T | None:
    """``read(data)`` of a raw subscription's bytes, or None with a warning (at most every 5 s)
    naming what could not be read and why."""
    try:
        return read(data)
    except CdrError as error:
        logger.warning(f"ignoring {what} that cannot be read: {error}", throttle_duration_sec=5.0)
        return None


def time_from_ns(stamp_ns: int) -> Time:
    """A builtin_interfaces/Time for a stamp in nanoseconds."""
    seconds, nanoseconds = divmod(int(stamp_ns), NANOSECONDS_PER_SECOND)
    return Time(sec=seconds, nanosec=nanoseconds)


def ns_from_time(stamp: Time | Duration) -> int:
    """Nanoseconds of a builtin_interfaces/Time (or Duration)."""
    return int(stamp.sec) * NANOSECONDS_PER_SECOND + int(stamp.nanosec)


def payload_message(msgtype: str, values: Mapping[str, object], stamp_ns: int) -> Any:
    """The rclpy ``acorn_interfaces`` message of type ``msgtype`` at ``stamp_ns`` from a payload's
    key/values (:func:`acorn.interfaces.to_fields`), built as the nodes build their bytes."""
    import importlib

    from rclpy.serialization import deserialize_message

    from acorn.bag.messages import payload_cdr

    package, _, name = msgtype.split("/")
    message_class = getattr(importlib.import_module(f"{package}.msg"), name)
    return deserialize_message(payload_cdr(stamp_ns, msgtype, values), message_class)


def read_key_values(message: Any) -> dict[str, str]:
    """The payload key/values of a stack message: the fields of a typed ``acorn_interfaces``
    message as text (:func:`acorn.interfaces.to_values`), or the first status of a DiagnosticArray."""
    module = type(message).__module__
    if module.startswith(f"{interfaces.PACKAGE}."):
        msgtype = f"{interfaces.PACKAGE}/msg/{type(message).__name__}"
        return interfaces.to_values(msgtype, {name: getattr(message, name) for name in message.get_fields_and_field_types()})
    if not message.status:
        return {}
    return {pair.key: pair.value for pair in message.status[0].values}


# -- joint vectors --------------------------------------------------------------------------


def float_array(values: Sequence[float] | np.ndarray) -> array.array[float]:
    """A float64 ``array.array`` (the fast path of rclpy's float64[] setters; no per-element checks)."""
    data = array.array("d")
    data.frombytes(np.ascontiguousarray(values, dtype=np.float64).reshape(-1).data.cast("B"))
    return data


def joint_state_message(
    names: Sequence[str],
    positions: Sequence[float] | np.ndarray,
    stamp_ns: int,
    *,
    velocities: Sequence[float] | np.ndarray | None = None,
    frame_id: str = "",
) -> JointState:
    """A sensor_msgs/JointState with ``positions`` (and optional ``velocities``) at ``stamp_ns``."""
    message = JointState()
    message.header.stamp = time_from_ns(stamp_ns)
    message.header.frame_id = frame_id
    message.name = list(names)
    message.position = float_array(positions)
    if velocities is not None:
        message.velocity = float_array(velocities)
    return message


def joint_positions(message: JointState) -> np.ndarray:
    """``(n,)`` float64 copy of a JointState's positions."""
    return np.array(message.position, dtype=np.float64)


def names_mismatch(names: Sequence[str], expected: Sequence[str]) -> str | None:
    """Why joint ``names`` do not fit ``expected`` (None if they do or are empty)."""
    if not names or tuple(names) == tuple(expected):
        return None
    return f"joint names {list(names)} differ from the expected order {list(expected)}"


# -- trajectories ---------------------------------------------------------------------------


def trajectory_message(names: Sequence[str], points: np.ndarray, stamp_ns: int) -> JointTrajectory:
    """A trajectory_msgs/JointTrajectory of ``(k, n)`` positions stamped ``stamp_ns``; point ``i``
    at ``time_from_start = i * DT`` (the step it is for, counted from the stamp's)."""
    message = JointTrajectory()
    message.header.stamp = time_from_ns(stamp_ns)
    message.joint_names = list(names)
    result = []
    for row, positions in enumerate(np.asarray(points, dtype=np.float64)):  # (k, n)
        seconds, nanoseconds = divmod(row * DT_NS, NANOSECONDS_PER_SECOND)
        result.append(
            JointTrajectoryPoint(positions=float_array(positions), time_from_start=Duration(sec=seconds, nanosec=nanoseconds))
        )
    message.points = result
    return message


def trajectory_contents(message: JointTrajectory) -> tuple[list[str], list[np.ndarray], list[int]]:
    """A JointTrajectory's joint names, its points' positions (a float64 array each, lengths as
    received) and their ``time_from_start`` [ns]."""
    points = [np.array(point.positions, dtype=np.float64) for point in message.points]
    times_ns = [ns_from_time(point.time_from_start) for point in message.points]
    return list(message.joint_names), points, times_ns


# -- images ---------------------------------------------------------------------------------


def image_message(image: np.ndarray, stamp_ns: int, *, frame_id: str = "top") -> Image:
    """A sensor_msgs/Image (rgb8) of an ``(H, W, 3)`` uint8 frame at ``stamp_ns``."""
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise ValueError(f"expected an (H, W, 3) uint8 RGB frame, got {image.shape} {image.dtype}")
    height, width = image.shape[:2]
    message = Image(height=height, width=width, encoding="rgb8", is_bigendian=0, step=width * 3)
    message.header.stamp = time_from_ns(stamp_ns)
    message.header.frame_id = frame_id
    data = array.array("B")
    data.frombytes(np.ascontiguousarray(image).reshape(-1).data)  # one copy, through the buffer protocol
    message.data = data
    return message


def image_problem(message: Image, *, height: int | None = None, width: int | None = None) -> str | None:
    """Why an Image cannot be read as an rgb8 frame (of the given size), or None."""
    if message.encoding != "rgb8":
        return f"image encoding is {message.encoding!r}, expected 'rgb8'"
    if height is not None and width is not None and (message.height, message.width) != (height, width):
        return f"image is {message.height}x{message.width}, expected {height}x{width}"
    if message.step != message.width * 3 or len(message.data) != message.height * message.step:
        return (
            f"image data has {len(message.data)} bytes and step {message.step}; an rgb8 "
            f"{message.height}x{message.width} frame needs step {message.width * 3} and "
            f"{message.height * message.width * 3} bytes"
        )
    return None


def image_array(message: Image) -> np.ndarray:
    """``(H, W, 3)`` uint8 view of an rgb8 Image (check :func:`image_problem` first)."""
    return np.frombuffer(message.data, dtype=np.uint8).reshape(message.height, message.width, 3)


# -- poses ----------------------------------------------------------------------------------


def pose_array_message(positions: np.ndarray, stamp_ns: int, *, frame_id: str = "world") -> PoseArray:
    """A geometry_msgs/PoseArray of ``(n, 3)`` positions [m] with identity orientations."""
    message = PoseArray()
    message.header.stamp = time_from_ns(stamp_ns)
    message.header.frame_id = frame_id
    poses = []
    for x, y, z in np.asarray(positions, dtype=np.float64).reshape(-1, 3):
        pose = Pose()
        pose.position.x, pose.position.y, pose.position.z = float(x), float(y), float(z)
        pose.orientation.w = 1.0
        poses.append(pose)
    message.poses = poses
    return message


def pose_positions(message: PoseArray) -> np.ndarray:
    """``(n, 3)`` float64 positions [m] of a PoseArray."""
    return np.array([[p.position.x, p.position.y, p.position.z] for p in message.poses], dtype=np.float64).reshape(-1, 3)
