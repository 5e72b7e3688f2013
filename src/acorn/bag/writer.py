"""BagWriter: one rosbag2 MCAP directory from raw CDR messages, with no ROS install.

Layout (what ``ros2 bag record -s mcap`` produces)::

    <path>/
      metadata.yaml          rosbag2 version 9, custom_data = our metadata
      <name>_0.mcap          profile 'ros2', ros2msg schemas, cdr channels, zstd chunks

Durability: a chunk is closed and handed to the OS (one ``write`` per chunk, no user-space
buffer) before the first message at least ``max_chunk_duration_ns`` of log time after the
chunk's first one, or ``max_chunk_wall_s`` of wall time after it, and when it grows over
``chunk_size`` bytes. After ``kill -9`` only the open chunk is lost: less than 0.5 s of log time
(at most 25 steps at 50 Hz) and less than 1 s of wall time with the defaults. A step's messages
share one stamp, so the time limits never split a step across chunks (a ``chunk_size`` split
can, with raw images: it keeps chunks, and the writer's latency spikes, small). Our metadata is also written as an MCAP metadata record
``acorn`` before the first chunk, so a bag that was never closed still says what it holds.
"""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path
from types import TracebackType
from typing import Literal, Self

from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from acorn import __version__ as acorn_version
from acorn.bag.metadata import (
    DEFAULT_QOS_YAML,
    TopicRecord,
    dump_yaml,
    load_yaml,
    parse_qos_yaml,
    render_metadata,
    write_metadata,
)
from acorn.bag.schemas import message_definition
from acorn.errors import BagError

# The MCAP metadata record holding the writer's metadata (also in metadata.yaml custom_data).
ACORN_METADATA_RECORD = "acorn"

_COMPRESSION: dict[str, CompressionType] = {
    "zstd": CompressionType.ZSTD,
    "none": CompressionType.NONE,
}


class _UnbufferedFile:
    """A file whose every ``write`` is a system call.

    mcap's writer already groups records and writes a closed chunk at once; a user-space
    buffer on top would keep the tail of a closed chunk in this process, where ``kill -9``
    loses it. (mcap wraps a ``RawIOBase`` in a ``BufferedWriter``, hence this small class.)
    """

    def __init__(self, path: Path) -> None:
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self._position = 0

    def write(self, data: bytes | bytearray | memoryview) -> int:
        view = memoryview(data)
        while view:
            written = os.write(self._fd, view)
            view = view[written:]
            self._position += written
        return len(data)

    def tell(self) -> int:
        return self._position

    def flush(self) -> None:
        """Nothing is buffered here."""

    def fsync(self) -> None:
        os.fsync(self._fd)

    def close(self) -> None:
        os.close(self._fd)


class BagWriter:
    """Write one rosbag2 MCAP bag directory; use as a context manager.

    Args:
        path: the bag directory to create; must not exist.
        metadata: string key/values stored in the bag (policy, noise preset, seed, versions...);
            written to ``metadata.yaml`` ``custom_data`` and to an MCAP metadata record.
        compression: chunk compression, ``"zstd"`` (default) or ``"none"``.
        chunk_size: close a chunk once its uncompressed size exceeds this [bytes].
        max_chunk_duration_ns: close a chunk once it spans this much log time [ns].
        max_chunk_wall_s: close a chunk this long after its first message [s] (checked on write).

    Example::

        with BagWriter(Path("bags/ep_0000"), metadata={"policy": "expert"}) as bag:
            bag.add_topic("/acorn/joint_states", "sensor_msgs/msg/JointState")
            bag.write("/acorn/joint_states", stamp_ns, cdr_bytes)
    """

    def __init__(
        self,
        path: Path,
        *,
        metadata: dict[str, str],
        compression: Literal["zstd", "none"] = "zstd",
        chunk_size: int = 4 * 1024 * 1024,
        max_chunk_duration_ns: int = 500_000_000,
        max_chunk_wall_s: float = 1.0,
    ) -> None:
        path = Path(path)
        if compression not in _COMPRESSION:
            raise BagError(
                f"unknown compression {compression!r}; choose one of {', '.join(_COMPRESSION)}"
            )
        if chunk_size <= 0 or max_chunk_duration_ns <= 0 or max_chunk_wall_s <= 0:
            raise BagError(
                "chunk_size, max_chunk_duration_ns and max_chunk_wall_s must be positive, got "
                f"{chunk_size}, {max_chunk_duration_ns}, {max_chunk_wall_s}"
            )
        bad = {k: v for k, v in metadata.items() if not isinstance(k, str) or not isinstance(v, str)}
        if bad:
            raise BagError(f"bag metadata must map str to str; convert these entries: {bad!r}")
        if path.exists():
            raise BagError(f"{path} exists already, not overwriting.")
        try:
            path.mkdir(parents=True)
        except OSError as error:
            raise BagError(f"cannot create bag directory {path}: {error}") from None

        self.path = path
        self.mcap_path = path / f"{path.name}_0.mcap"
        self.metadata = dict(metadata)
        self._max_chunk_duration_ns = max_chunk_duration_ns
        self._max_chunk_wall_s = max_chunk_wall_s
        self._lock = threading.Lock()
        self._file = _UnbufferedFile(self.mcap_path)
        self._mcap = McapWriter(
            self._file,  # type: ignore[arg-type]  # duck-typed stream: write/tell/flush
            chunk_size=chunk_size,
            compression=_COMPRESSION[compression],
        )
        self._mcap.start(profile="ros2", library=f"acorn-{acorn_version}")
        self._mcap.add_metadata(ACORN_METADATA_RECORD, self.metadata)
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._topics: dict[str, TopicRecord] = {}
        self._counts: dict[str, int] = {}
        self._start_ns: int | None = None
        self._end_ns = 0
        self._chunk_start_ns: int | None = None
        self._chunk_wall_start = 0.0
        self._closed = False

    # -- context manager ----------------------------------------------------------------------
    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()

    # -- topics and messages ------------------------------------------------------------------
    def add_topic(self, name: str, msgtype: str, *, qos_profile_yaml: str | None = None) -> None:
        """Declare a topic before writing to it.

        Args:
            name: topic name, e.g. ``"/acorn/joint_states"``.
            msgtype: ``"pkg/msg/Name"`` of a standard Jazzy type; its schema is generated.
            qos_profile_yaml: the publisher's offered QoS profiles as rosbag2 writes them (a
                YAML list); rclpy's default profile when None. ``ros2 bag play`` uses it.

        Raises:
            BagError: the topic exists already, the type is unknown or the QoS is not YAML.
        """
        qos_yaml = DEFAULT_QOS_YAML if qos_profile_yaml is None else qos_profile_yaml.strip()
        parse_qos_yaml(qos_yaml, what=f"topic {name}")  # refuse bad YAML now, not at close
        with self._lock:
            self._check_open()
            if name in self._channels:
                raise BagError(f"topic {name} was added already (type {self._topics[name].msgtype})")
            text, type_hash = message_definition(msgtype)
            if msgtype not in self._schemas:
                self._schemas[msgtype] = self._mcap.register_schema(
                    name=msgtype, encoding="ros2msg", data=text.encode("utf-8")
                )
            self._channels[name] = self._mcap.register_channel(
                topic=name,
                message_encoding="cdr",
                schema_id=self._schemas[msgtype],
                metadata={"offered_qos_profiles": qos_yaml, "topic_type_hash": type_hash},
            )
            self._topics[name] = TopicRecord(name, msgtype, 0, qos_yaml, type_hash)
            self._counts[name] = 0

    @property
    def topics(self) -> dict[str, str]:
        """Topic name -> message type, for every added topic."""
        return {name: topic.msgtype for name, topic in self._topics.items()}

    @property
    def message_counts(self) -> dict[str, int]:
        """Topic name -> messages written so far."""
        return dict(self._counts)

    def write(self, topic: str, log_time_ns: int, cdr: bytes | bytearray | memoryview) -> None:
        """Write one CDR-serialised message.

        Args:
            topic: an added topic.
            log_time_ns: the message's sim-time stamp [ns]; also its publish time.
            cdr: the serialised message with its 4-byte CDR encapsulation header, as an rclpy
                raw subscription or rosbags' ``serialize_cdr`` gives it.

        Raises:
            BagError: unknown topic, negative time, or the bag is closed.
        """
        channel = self._channels.get(topic)
        if channel is None:
            known = ", ".join(sorted(self._channels)) or "none yet"
            raise BagError(f"topic {topic} was not added with add_topic; added: {known}")
        if log_time_ns < 0:
            raise BagError(f"log time must be >= 0 ns, got {log_time_ns} on {topic}")
        with self._lock:
            self._check_open()
            now = time.monotonic()
            # Close the open chunk *before* a message past its time limit, so that the messages
            # of one control step (one stamp) never straddle two chunks: what survives a kill -9
            # is whole steps.
            if self._chunk_start_ns is not None and (
                log_time_ns - self._chunk_start_ns >= self._max_chunk_duration_ns
                or now - self._chunk_wall_start >= self._max_chunk_wall_s
            ):
                self._flush_chunk()
            if self._chunk_start_ns is None:
                self._chunk_start_ns, self._chunk_wall_start = log_time_ns, now
            sequence = self._counts[topic]
            self._mcap.add_message(
                channel_id=channel,
                log_time=log_time_ns,
                data=bytes(cdr),
                publish_time=log_time_ns,
                sequence=sequence & 0xFFFFFFFF,
            )
            self._counts[topic] = sequence + 1
            self._start_ns = log_time_ns if self._start_ns is None else min(self._start_ns, log_time_ns)
            self._end_ns = max(self._end_ns, log_time_ns)

    def flush(self) -> None:
        """Close the open chunk now and hand it to the OS."""
        with self._lock:
            self._check_open()
            self._flush_chunk()

    def _flush_chunk(self) -> None:
        self._mcap.flush()  # finalises the chunk (if it has messages) and writes it
        self._chunk_start_ns = None

    # -- closing ------------------------------------------------------------------------------
    def close(self) -> None:
        """Finalise the MCAP file (summary, footer) and write ``metadata.yaml``; idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            topics = [
                TopicRecord(t.name, t.msgtype, self._counts[t.name], t.qos_yaml, t.type_hash)
                for t in self._topics.values()
            ]
            text = render_metadata(
                mcap_name=self.mcap_path.name,
                topics=topics,
                start_ns=self._start_ns or 0,
                end_ns=self._end_ns,
                custom_data={str(k): str(v) for k, v in self.metadata.items()},
            )
            try:
                self._mcap.flush()
                # rosbag2_storage_mcap embeds the same YAML in a 'rosbag2' metadata record.
                info = dump_yaml(load_yaml(text)["rosbag2_bagfile_information"])
                self._mcap.add_metadata("rosbag2", {"serialized_metadata": info})
                self._mcap.finish()
                self._file.fsync()
            finally:
                self._file.close()
            write_metadata(self.path, text)

    @property
    def bytes_on_disk(self) -> int:
        """Bytes of the MCAP file handed to the OS so far (closed chunks)."""
        return self._file.tell()

    @property
    def closed(self) -> bool:
        """True once :meth:`close` ran."""
        return self._closed

    def _check_open(self) -> None:
        if self._closed:
            raise BagError(f"bag {self.path} is closed; open a new BagWriter for a new bag")
