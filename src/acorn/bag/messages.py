"""CDR messages of the stack's topics built without ROS (rosbags' Jazzy typestore).

Tests, benchmarks and synthetic bags use these; the nodes publish the same types through rclpy.
Key/value payloads follow :mod:`acorn.topics`: one DiagnosticStatus whose ``values`` hold the
keys, numbers written with ``repr`` so they round-trip exactly.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from acorn.bag.schemas import jazzy_typestore


def _types() -> Any:
    return jazzy_typestore().types


def stamp_of(time_ns: int) -> Any:
    """A ``builtin_interfaces/msg/Time`` for a time in nanoseconds."""
    types = _types()
    return types["builtin_interfaces/msg/Time"](
        sec=int(time_ns // 1_000_000_000), nanosec=int(time_ns % 1_000_000_000)
    )


def time_ns_of(stamp: Any) -> int:
    """Nanoseconds of a ``builtin_interfaces/msg/Time`` (rosbags or rclpy message)."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def header(time_ns: int, frame_id: str = "") -> Any:
    """A ``std_msgs/msg/Header`` at ``time_ns``."""
    return _types()["std_msgs/msg/Header"](stamp=stamp_of(time_ns), frame_id=frame_id)


def serialize(message: Any, msgtype: str) -> bytes:
    """CDR bytes (with the encapsulation header) of a rosbags message."""
    return bytes(jazzy_typestore().serialize_cdr(message, msgtype))


def deserialize(cdr: bytes | memoryview, msgtype: str) -> Any:
    """A rosbags message from CDR bytes of a standard Jazzy type."""
    return jazzy_typestore().deserialize_cdr(cdr, msgtype)


def joint_state(
    time_ns: int,
    names: Sequence[str],
    position: np.ndarray,
    velocity: np.ndarray | None = None,
) -> bytes:
    """``sensor_msgs/msg/JointState`` CDR: positions (N,) [rad or normalised gripper]."""
    empty = np.zeros(0, dtype=np.float64)
    message = _types()["sensor_msgs/msg/JointState"](
        header=header(time_ns),
        name=list(names),
        position=np.asarray(position, dtype=np.float64),
        velocity=empty if velocity is None else np.asarray(velocity, dtype=np.float64),
        effort=empty,
    )
    return serialize(message, "sensor_msgs/msg/JointState")


def pose_array(time_ns: int, positions: np.ndarray, frame_id: str = "world") -> bytes:
    """``geometry_msgs/msg/PoseArray`` CDR from positions (K, 3) [m], identity orientations."""
    types = _types()
    poses = [
        types["geometry_msgs/msg/Pose"](
            position=types["geometry_msgs/msg/Point"](x=float(p[0]), y=float(p[1]), z=float(p[2])),
            orientation=types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        )
        for p in np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    ]
    message = types["geometry_msgs/msg/PoseArray"](header=header(time_ns, frame_id), poses=poses)
    return serialize(message, "geometry_msgs/msg/PoseArray")


def key_values(time_ns: int, name: str, values: Mapping[str, object], level: int = 0) -> bytes:
    """``diagnostic_msgs/msg/DiagnosticArray`` CDR with one status holding ``values``.

    Strings are written as they are, every other value with ``repr`` (floats round-trip).
    """
    types = _types()
    pairs = [
        types["diagnostic_msgs/msg/KeyValue"](key=k, value=v if isinstance(v, str) else repr(v))
        for k, v in values.items()
    ]
    status = types["diagnostic_msgs/msg/DiagnosticStatus"](
        level=level, name=name, message="", hardware_id="", values=pairs
    )
    message = types["diagnostic_msgs/msg/DiagnosticArray"](header=header(time_ns), status=[status])
    return serialize(message, "diagnostic_msgs/msg/DiagnosticArray")


def joint_trajectory(
    time_ns: int, names: Sequence[str], positions: np.ndarray, dt_s: float
) -> bytes:
    """``trajectory_msgs/msg/JointTrajectory`` CDR from a chunk (k, N), points ``dt_s`` apart."""
    types = _types()
    empty = np.zeros(0, dtype=np.float64)
    points = []
    for index, row in enumerate(np.asarray(positions, dtype=np.float64)):
        offset_ns = round(index * dt_s * 1e9)
        points.append(
            types["trajectory_msgs/msg/JointTrajectoryPoint"](
                positions=row,
                velocities=empty,
                accelerations=empty,
                effort=empty,
                time_from_start=types["builtin_interfaces/msg/Duration"](
                    sec=offset_ns // 1_000_000_000, nanosec=offset_ns % 1_000_000_000
                ),
            )
        )
    message = types["trajectory_msgs/msg/JointTrajectory"](
        header=header(time_ns), joint_names=list(names), points=points
    )
    return serialize(message, "trajectory_msgs/msg/JointTrajectory")


def clock(time_ns: int) -> bytes:
    """``rosgraph_msgs/msg/Clock`` CDR."""
    return serialize(_types()["rosgraph_msgs/msg/Clock"](clock=stamp_of(time_ns)), "rosgraph_msgs/msg/Clock")


def image(time_ns: int, pixels: np.ndarray, frame_id: str = "camera_top") -> bytes:
    """``sensor_msgs/msg/Image`` CDR, rgb8, from (H, W, 3) uint8."""
    pixels = np.ascontiguousarray(pixels, dtype=np.uint8)  # (H, W, 3)
    height, width = pixels.shape[:2]
    message = _types()["sensor_msgs/msg/Image"](
        header=header(time_ns, frame_id),
        height=height,
        width=width,
        encoding="rgb8",
        is_bigendian=0,
        step=width * 3,
        data=pixels.reshape(-1),
    )
    return serialize(message, "sensor_msgs/msg/Image")


def values_of(diagnostic_array: Any) -> dict[str, str]:
    """The key/values of the first status of a decoded DiagnosticArray ({} when empty)."""
    if not diagnostic_array.status:
        return {}
    return {kv.key: kv.value for kv in diagnostic_array.status[0].values}
