"""CDR messages of the stack's topics built without ROS (rosbags' Jazzy typestore).

Tests, benchmarks and synthetic bags use these; the nodes publish the same types through rclpy.
Key/value payloads follow :mod:`acorn.topics`: one DiagnosticStatus whose ``values`` hold the
keys, numbers written with ``repr`` so they round-trip exactly.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from acorn import interfaces
from acorn.bag.schemas import jazzy_typestore
from acorn.errors import CdrError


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
    time_ns: int, names: Sequence[str], positions: np.ndarray, dt_s: float, times_ns: Sequence[int] | None = None
) -> bytes:
    """``trajectory_msgs/msg/JointTrajectory`` CDR from a chunk (k, N), points ``dt_s`` apart from
    0 (or at ``times_ns``)."""
    types = _types()
    empty = np.zeros(0, dtype=np.float64)
    points = []
    for index, row in enumerate(np.asarray(positions, dtype=np.float64)):
        offset_ns = round(index * dt_s * 1e9) if times_ns is None else int(times_ns[index])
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


def values_of(message: Any) -> dict[str, str]:
    """The payload key/values of a decoded stack message: a typed ``acorn_interfaces`` message's
    fields as text (:func:`acorn.interfaces.to_values`), or the first status of a DiagnosticArray
    (what these topics were before that package, and what older bags hold; {} when empty)."""
    msgtype = getattr(message, "__msgtype__", "")
    if msgtype.startswith(f"{interfaces.PACKAGE}/"):
        return interfaces.to_values(msgtype, fields_of(message))
    if not message.status:
        return {}
    return {kv.key: kv.value for kv in message.status[0].values}


def read_values(msgtype: str, cdr: bytes | memoryview) -> dict[str, str]:
    """The payload key/values of one typed stack message's CDR (a live subscription's bytes).

    Raises:
        CdrError: the bytes are not the CDR of ``msgtype``.
    """
    return read_stamped_values(msgtype, cdr)[1]


def read_stamped_values(msgtype: str, cdr: bytes | memoryview) -> tuple[int, dict[str, str]]:
    """The header stamp [ns] and the payload key/values of one typed stack message's CDR.

    Raises:
        CdrError: the bytes are not the CDR of ``msgtype``.
    """
    try:
        message = deserialize(cdr, msgtype)
        return time_ns_of(message.header.stamp), values_of(message)
    except Exception as error:  # noqa: BLE001 - rosbags raises several types for bytes that are not the type
        raise CdrError(f"not the CDR of {msgtype}: {error}") from None


def payload_cdr(time_ns: int, msgtype: str, values: Mapping[str, object]) -> bytes:
    """CDR of a stack message from a payload's key/values (:func:`acorn.interfaces.to_fields`)."""
    return stack_message(time_ns, msgtype, interfaces.to_fields(msgtype, values))


def message_fields(msgtype: str) -> tuple[str, ...]:
    """The field names of a message type in definition order (``header`` included)."""
    return tuple(name for name, _ in jazzy_typestore().fielddefs[msgtype][1])


def blank_fields(msgtype: str, **given: Any) -> dict[str, Any]:
    """Every field of a flat stack message but its header: ``given`` ones, the others blank (NaN
    for floats, 0 for integers and booleans false, "" for strings, [] for arrays)."""
    from rosbags.typesys.store import Nodetype

    out: dict[str, Any] = {}
    for name, (kind, detail) in jazzy_typestore().fielddefs[msgtype][1]:
        if name == "header":
            continue
        if name in given:
            out[name] = given.pop(name)
        elif kind != Nodetype.BASE:
            out[name] = []
        else:
            base = str(detail[0])
            out[name] = math.nan if base.startswith("float") else "" if base == "string" else False if base == "bool" else 0
    if given:
        raise TypeError(f"{msgtype} has no field {', '.join(sorted(given))}")
    return out


def stack_message(time_ns: int, msgtype: str, fields: Mapping[str, Any]) -> bytes:
    """CDR of one of the stack's ``acorn_interfaces`` messages: ``header`` stamped ``time_ns``, the
    other fields from ``fields`` (every one the ``.msg`` has, no other).

    Raises:
        TypeError: a field is missing or unknown (the ``.msg`` file is the one definition).
    """
    from rosbags.typesys.store import Nodetype

    values = dict(fields)
    for name, (kind, detail) in jazzy_typestore().fielddefs[msgtype][1]:
        if kind in (Nodetype.SEQUENCE, Nodetype.ARRAY) and name in values:
            element: Any = detail[0]  # (element kind, (base type, bound)) of the sequence
            if element[0] == Nodetype.BASE and element[1][0] in _NUMPY_TYPES:  # rosbags wants numpy arrays here
                values[name] = np.asarray(values[name], dtype=_NUMPY_TYPES[element[1][0]])
    return serialize(_types()[msgtype](header=header(time_ns), **values), msgtype)


#: numpy dtypes of the numeric base types, for sequences of them
_NUMPY_TYPES: dict[str, str] = {
    "float64": "float64", "float32": "float32", "int64": "int64", "uint64": "uint64", "int32": "int32",
    "uint32": "uint32", "int16": "int16", "uint16": "uint16", "int8": "int8", "uint8": "uint8", "bool": "bool",
}


def fields_of(message: Any) -> dict[str, Any]:
    """The fields of a decoded stack message but its header (arrays as lists)."""
    out: dict[str, Any] = {}
    for name in message_fields(message.__msgtype__):
        if name == "header":
            continue
        value = getattr(message, name)
        out[name] = value.tolist() if isinstance(value, np.ndarray) else value
    return out


def safety_terms(time_ns: int, fields: Mapping[str, Any]) -> bytes:
    """``acorn_interfaces/msg/SafetyTerms`` CDR of one step's safety terms."""
    return stack_message(time_ns, interfaces.SAFETY_TERMS, fields)
