"""Plain CDR (XCDR1) of the stack's per-step messages, written and read without rclpy.

Every control step the sim publishes a sensor_msgs/JointState, an acorn_interfaces/SimStep, a
geometry_msgs/PoseArray and a rosgraph_msgs/Clock, and the policy and noise nodes JointStates of
the action and command. Building them as rclpy message objects and serialising them in rclpy
costs several times what writing their CDR bytes here does (the ROS package's message benchmark, ``bench/messages.py``
prints both, per type), and a publisher takes the bytes as they are (``Publisher.publish(bytes)``).
The readers are as direct: a ``raw=True`` subscription's bytes are read here into the values the
core takes. (The stack's other typed messages, with arrays and strings, are written through
rosbags' typestore, :mod:`acorn.bag.messages`, which the same benchmark measures beside rclpy.)

The bytes are what rclpy's serialiser writes (``rclpy.serialization.serialize_message``),
except that padding is zero here (Fast CDR leaves whatever its buffer held); both decode to equal
messages in rclpy and rosbags, which the tests check. Readers take little- and big-endian CDR.

Layout (offsets count from the end of the 4-byte encapsulation header; a primitive is aligned
to its size): ``std_msgs/Header`` = int32 sec, uint32 nanosec, string frame_id; a string =
uint32 length including the NUL, UTF-8 bytes, NUL; a sequence = uint32 count, then its items.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from acorn.errors import CdrError
from acorn.payloads import format_value

#: The encapsulation header of little-endian plain CDR (rclpy's on every platform we run).
CDR_LE = b"\x00\x01\x00\x00"
_NS = 1_000_000_000
_U32 = {"<": struct.Struct("<I"), ">": struct.Struct(">I")}
_STAMP = {"<": struct.Struct("<iI"), ">": struct.Struct(">iI")}
_F64 = {"<": np.dtype("<f8"), ">": np.dtype(">f8")}


class _Writer:
    __slots__ = ("data",)

    def __init__(self, prefix: bytes = CDR_LE) -> None:
        self.data = bytearray(prefix)

    def align(self, size: int) -> None:
        padding = -(len(self.data) - 4) % size
        if padding:
            self.data += bytes(padding)

    def u32(self, value: int) -> None:
        self.align(4)
        self.data += _U32["<"].pack(value)

    def stamp(self, stamp_ns: int) -> None:
        self.align(4)
        seconds, nanoseconds = divmod(int(stamp_ns), _NS)
        self.data += _STAMP["<"].pack(seconds, nanoseconds)

    def string(self, text: str) -> None:
        encoded = text.encode()
        self.u32(len(encoded) + 1)
        self.data += encoded
        self.data.append(0)

    def f64_sequence(self, values: Sequence[float] | np.ndarray | None) -> None:
        if values is None:
            self.u32(0)
            return
        array = np.ascontiguousarray(values, dtype=_F64["<"]).reshape(-1)
        self.u32(array.size)
        if array.size:
            self.align(8)
            self.data += array.tobytes()


class _Reader:
    __slots__ = ("data", "end", "offset", "order")

    def __init__(self, data: bytes | bytearray | memoryview, what: str) -> None:
        self.data = memoryview(data).cast("B") if not isinstance(data, bytes) else data
        if len(self.data) < 4 or self.data[0] != 0 or self.data[1] not in (0, 1):
            head = bytes(self.data[:4]).hex()
            raise CdrError(f"{what}: not plain CDR (encapsulation header 0x{head}, expected 0x0001 or 0x0000)")
        self.order = "<" if self.data[1] == 1 else ">"
        self.offset = 4
        self.end = len(self.data)

    def _need(self, size: int, what: str) -> None:
        if self.offset + size > self.end:
            raise CdrError(f"CDR ends at byte {self.end} inside {what} (needs {self.offset + size})")

    def align(self, size: int) -> None:
        self.offset += -(self.offset - 4) % size

    def u32(self, what: str = "a count") -> int:
        self.align(4)
        self._need(4, what)
        value: int = _U32[self.order].unpack_from(self.data, self.offset)[0]
        self.offset += 4
        return value

    def stamp(self) -> int:
        self.align(4)
        self._need(8, "a stamp")
        seconds, nanoseconds = _STAMP[self.order].unpack_from(self.data, self.offset)
        self.offset += 8
        return int(seconds) * _NS + int(nanoseconds)

    def string(self) -> str:
        size = self.u32("a string length")
        self._need(size, "a string")
        if size == 0:  # not what ROS writes, but a valid empty string in CDR
            return ""
        text = bytes(self.data[self.offset : self.offset + size - 1]).decode(errors="replace")
        self.offset += size
        return text

    def octet(self) -> int:
        self._need(1, "an octet")
        value = int(self.data[self.offset])
        self.offset += 1
        return value

    def f64_sequence(self, what: str) -> np.ndarray:
        count = self.u32(f"the length of {what}")
        if not count:
            return np.zeros(0)
        self.align(8)
        self._need(8 * count, what)
        values = np.frombuffer(self.data, dtype=_F64[self.order], count=count, offset=self.offset)
        self.offset += 8 * count
        return values.astype(np.float64)  # a copy in native order: the bytes are not ours to keep


# -- sensor_msgs/JointState ---------------------------------------------------------------------


@dataclass(frozen=True)
class JointStateValues:
    """What a sensor_msgs/JointState carries: ``names`` as sent, each vector ``(n,)`` float64."""

    stamp_ns: int
    names: tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


class JointStateCodec:
    """sensor_msgs/JointState of a fixed joint order: the header's frame_id and the names are
    written once per frame_id, and a message whose names are those bytes is read without
    decoding them."""

    def __init__(self, names: Sequence[str]) -> None:
        self.names = tuple(names)
        self._prefixes: dict[str, bytes] = {}
        prefix, start = self._prefix_and_names_start("")
        self._names = prefix[start:]  # starts 4-aligned whatever the frame_id: the same bytes after any

    def _prefix_and_names_start(self, frame_id: str) -> tuple[bytes, int]:
        writer = _Writer()
        writer.stamp(0)
        writer.string(frame_id)
        writer.align(4)
        start = len(writer.data)
        writer.u32(len(self.names))
        for name in self.names:
            writer.string(name)
        return bytes(writer.data), start

    def _prefix(self, frame_id: str) -> bytes:
        """The bytes up to the position sequence, the stamp zeroed."""
        prefix = self._prefixes.get(frame_id)
        if prefix is None:
            prefix = self._prefixes[frame_id] = self._prefix_and_names_start(frame_id)[0]
        return prefix

    def encode(
        self, stamp_ns: int, positions: Sequence[float] | np.ndarray, *,
        velocities: Sequence[float] | np.ndarray | None = None, frame_id: str = "",
    ) -> bytes:
        """The CDR of a JointState of :attr:`names` with ``positions`` (and ``velocities``; no efforts)."""
        writer = _Writer(self._prefix(frame_id))
        seconds, nanoseconds = divmod(int(stamp_ns), _NS)
        _STAMP["<"].pack_into(writer.data, 4, seconds, nanoseconds)
        writer.f64_sequence(positions)
        writer.f64_sequence(velocities)
        writer.f64_sequence(None)
        return bytes(writer.data)

    def decode(self, data: bytes | bytearray | memoryview) -> JointStateValues:
        """The values of a JointState's CDR (any names; :attr:`names` are recognised by their bytes).

        Raises:
            CdrError: not the CDR of a JointState.
        """
        reader = _Reader(data, "joint state")
        stamp_ns = reader.stamp()
        reader.string()  # frame_id
        reader.align(4)
        end = reader.offset + len(self._names)
        if reader.order == "<" and bytes(reader.data[reader.offset : end]) == self._names:
            names, reader.offset = self.names, end
        else:
            names = tuple(reader.string() for _ in range(reader.u32("the number of names")))
        position = reader.f64_sequence("the positions")
        velocity = reader.f64_sequence("the velocities")
        effort = reader.f64_sequence("the efforts")
        return JointStateValues(stamp_ns, names, position, velocity, effort)


@lru_cache(maxsize=16)
def joint_state_codec(names: tuple[str, ...]) -> JointStateCodec:
    """The codec of a joint order (one per order in use: the stack's, or what a foreign policy sends)."""
    return JointStateCodec(names)


# -- flat stack messages (a header, then fixed-size fields), layouts from the .msg files -------

#: struct codes of the fixed-size ROS base types.
_STRUCT_CODES: dict[str, str] = {
    "bool": "?", "byte": "B", "octet": "B", "char": "B", "uint8": "B", "int8": "b", "uint16": "H", "int16": "h",
    "uint32": "I", "int32": "i", "uint64": "Q", "int64": "q", "float32": "f", "float64": "d",
}


class FlatMessageCodec:
    """CDR of a stack message that is a ``std_msgs/Header`` and then fixed-size fields only (the
    sim step), written and read with one ``struct`` each way. The field order and types are those
    of the ``.msg`` file (:func:`acorn.interfaces.field_types`); a test compares the bytes with
    rclpy's serialisation of the same message."""

    __slots__ = ("fields", "msgtype", "layout", "_codes", "_readers")

    def __init__(self, msgtype: str) -> None:
        from acorn import interfaces

        types = interfaces.field_types(msgtype)
        unknown = {name: base for name, base in types.items() if base not in _STRUCT_CODES}
        if unknown:
            raise CdrError(f"{msgtype} is not flat: {unknown} are not fixed-size fields")
        self.msgtype = msgtype
        self.fields: tuple[str, ...] = tuple(types)
        self._codes = tuple(_STRUCT_CODES[types[name]] for name in self.fields)
        self._readers: dict[tuple[str, int], struct.Struct] = {}
        #: what encode writes after the encapsulation header: the stamp, an empty frame_id (length
        #: 1, its NUL), then the fields from offset 13 (padding as "x": unpacking skips it)
        self.layout = struct.Struct("<iIIB" + self._field_codes(13))

    def _field_codes(self, offset: int) -> str:
        """The struct codes of the fields from ``offset`` (counted after the encapsulation header),
        each primitive aligned to its size as CDR aligns it."""
        codes = []
        for code in self._codes:
            size = struct.calcsize(code)
            padding = -offset % size
            codes.append("x" * padding + code)
            offset += padding + size
        return "".join(codes)

    def encode(self, stamp_ns: int, values: Mapping[str, object]) -> bytes:
        """The CDR of the message at ``stamp_ns`` with ``values`` (every field by name).

        Raises:
            CdrError: a field is missing or its value does not fit its type.
        """
        seconds, nanoseconds = divmod(int(stamp_ns), _NS)
        try:
            return CDR_LE + self.layout.pack(seconds, nanoseconds, 1, 0, *[values[name] for name in self.fields])
        except (KeyError, struct.error) as error:
            raise CdrError(f"{self.msgtype}: cannot write {dict(values)}: {error}") from None

    def decode(self, data: bytes | bytearray | memoryview) -> tuple[int, dict[str, object]]:
        """The header stamp [ns] and the fields (Python bool, int, float) of the message's CDR, in
        either byte order and with any frame_id.

        Raises:
            CdrError: not plain CDR, or too short for the message.
        """
        reader = _Reader(data, self.msgtype)
        stamp_ns = reader.stamp()
        reader.string()  # frame_id
        key = (reader.order, (reader.offset - 4) % 8)
        layout = self._readers.get(key)
        if layout is None:
            layout = self._readers[key] = struct.Struct(reader.order + self._field_codes(key[1]))
        reader._need(layout.size, f"the fields of {self.msgtype}")
        return stamp_ns, dict(zip(self.fields, layout.unpack_from(reader.data, reader.offset), strict=True))

    def read_values(self, data: bytes | bytearray | memoryview) -> tuple[int, dict[str, str]]:
        """The header stamp [ns] and the fields as payload text (what :mod:`acorn.payloads` parses)."""
        stamp_ns, fields = self.decode(data)
        return stamp_ns, {name: format_value(value) for name, value in fields.items()}


@lru_cache(maxsize=16)
def flat_codec(msgtype: str) -> FlatMessageCodec:
    """The codec of a flat stack message type (built once from its ``.msg`` file)."""
    return FlatMessageCodec(msgtype)


# -- rosgraph_msgs/Clock --------------------------------------------------------------------------


def clock_cdr(stamp_ns: int) -> bytes:
    """The CDR of a rosgraph_msgs/Clock at ``stamp_ns``."""
    seconds, nanoseconds = divmod(int(stamp_ns), _NS)
    return CDR_LE + _STAMP["<"].pack(seconds, nanoseconds)


# -- geometry_msgs/PoseArray --------------------------------------------------------------------


def pose_array_cdr(positions: np.ndarray, stamp_ns: int, *, frame_id: str = "world") -> bytes:
    """The CDR of a PoseArray of ``(n, 3)`` positions [m] with identity orientations."""
    points = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    writer = _Writer()
    writer.stamp(stamp_ns)
    writer.string(frame_id)
    writer.u32(len(points))
    if len(points):
        poses = np.zeros((len(points), 7), dtype=_F64["<"])  # x y z, then the quaternion x y z w
        poses[:, :3] = points
        poses[:, 6] = 1.0
        writer.align(8)
        writer.data += poses.tobytes()
    return bytes(writer.data)


def read_pose_positions(data: bytes | bytearray | memoryview) -> tuple[int, np.ndarray]:
    """The header stamp [ns] and the ``(n, 3)`` float64 positions of a PoseArray's CDR.

    Raises:
        CdrError: not the CDR of a PoseArray.
    """
    reader = _Reader(data, "pose array")
    stamp_ns = reader.stamp()
    reader.string()  # frame_id
    count = reader.u32("the number of poses")
    if not count:
        return stamp_ns, np.zeros((0, 3))
    reader.align(8)
    reader._need(56 * count, "the poses")
    poses = np.frombuffer(reader.data, dtype=_F64[reader.order], count=7 * count, offset=reader.offset)
    return stamp_ns, poses.reshape(count, 7)[:, :3].astype(np.float64)
