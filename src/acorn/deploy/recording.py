# Over 400 lines: the recorder's lifecycle (bag per episode, free-space checks, failure once, loss
# accounting in metadata): one state machine, kept together so every failure path is in view.
"""The monitor's recorder: one rosbag2 MCAP bag per episode, from raw CDR bytes, ROS-free.

The ROS node subscribes with ``raw=True`` and hands every message's CDR bytes here untouched;
this module decides what is written, when a bag opens and closes, and with which log time.

* Log time = the message's sim-time stamp, read straight from the CDR bytes: every recorded type
  starts with a ``std_msgs/Header`` (whose first field is the stamp) or is
  ``rosgraph_msgs/Clock`` (whose only field is the time), so the stamp is always the 8 bytes after
  the 4-byte encapsulation header. Nothing is deserialised on the hot path.
* A bag opens at the episode's start event and closes at its end event (after a short grace so
  the last step's messages, which may arrive after the event, are in), at the next start, or at
  shutdown. Messages that arrive before the start event but carry a stamp >= the start stamp
  (the reset observation races the event) are buffered and written when the bag opens.
* Images (:class:`ImageRecording`; :mod:`acorn.bag.images` has the measured sizes and the
  compressor):
  ``raw`` (every frame as published; zstd chunks make a 400-step episode ~10-12 MB), ``compressed``
  (JPEG, or ``compressed:png``, as sensor_msgs/CompressedImage on ``<topic>/compressed``),
  ``every_nth:N`` (every N-th frame from the episode start; combinable: ``compressed,every_nth:5``),
  ``off``.
* Nothing is lost silently: :func:`check_bag_dir` proves the folder takes files (the node calls
  it at start-up); before each episode the folder must have room for the expected bag
  (:meth:`EpisodeRecorder.start_episode`); a failed write stops the episode's recording and
  raises :class:`BagError` with the reason once (the node logs it after :data:`RECORDING_FAILED`,
  which the launcher looks for). At close the bag's metadata gets, per topic, the messages the
  publishers sent in the episode (``sent:<topic>``: the sim's own counts from its end event, or
  the span of the publication sequence numbers received) next to those the recorder received for
  it (``recorded:<topic>``, before ``every_nth`` thinning), and ``lost_messages`` summing up the
  topics that lost some (:func:`message_losses` reads them back).
"""

from __future__ import annotations

import re
import shutil
import struct
import tempfile
import time
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Final, Literal, Protocol

from acorn import topics
from acorn.errors import BagError, ConfigError

#: Logged by safety_monitor_node once every recorded topic's subscription has matched a publisher
#: (the launcher waits for it: what is published before the match is not in the bag).
RECORDING_READY: Final = "recording ready: every recorded topic is matched"
#: Starts the line safety_monitor_node logs when an episode's recording fails (the launcher looks
#: for ``f"{RECORDING_FAILED} for episode {id}: {reason}"``).
RECORDING_FAILED: Final = "recording failed"
#: Bag metadata keys of the per-topic counts (``sent:/acorn/joint_states`` ...).
SENT_PREFIX: Final = topics.SENT_KEY_PREFIX
RECORDED_PREFIX: Final = topics.RECORDED_KEY_PREFIX
LOST_KEY: Final = "lost_messages"
IMAGE_MODES: Final[tuple[str, ...]] = ("raw", "compressed", "compressed:png", "every_nth:N", "off")
_CDR_STAMP = struct.Struct("<iI")  # builtin_interfaces/Time: int32 sec, uint32 nanosec (LE)
_CDR_STAMP_BE = struct.Struct(">iI")
#: (raw Image CDR) -> (CompressedImage CDR), header kept.
Compressor = Callable[[bytes], bytes]


def cdr_stamp_ns(cdr: bytes | memoryview) -> int:
    """The stamp [ns] of a CDR message that starts with a Header or a Time (e.g. Clock).

    Raises:
        BagError: if the bytes are too short or not CDR.
    """
    if len(cdr) < 12:
        raise BagError(f"CDR message of {len(cdr)} bytes is too short to hold a stamp")
    kind = cdr[1]
    if kind == 1:  # CDR_LE
        seconds, nanoseconds = _CDR_STAMP.unpack_from(cdr, 4)
    elif kind == 0:  # CDR_BE
        seconds, nanoseconds = _CDR_STAMP_BE.unpack_from(cdr, 4)
    else:
        raise BagError(f"unsupported CDR encapsulation 0x{cdr[0]:02x}{cdr[1]:02x} (expected plain CDR)")
    return int(seconds) * 1_000_000_000 + int(nanoseconds)


@dataclass(frozen=True)
class ImageRecording:
    """How camera frames are recorded.

    Attributes:
        mode: ``raw`` (sensor_msgs/Image as received), ``jpeg`` / ``png``
            (sensor_msgs/CompressedImage on ``<topic>/compressed``), or ``off``.
        every_n: keep frames 0, n, 2n, ... of an episode (1 = every frame).
    """

    mode: Literal["raw", "jpeg", "png", "off"] = "raw"
    every_n: int = 1

    def __post_init__(self) -> None:
        if self.mode not in ("raw", "jpeg", "png", "off"):
            raise ConfigError(f"image mode {self.mode!r} unknown; choose raw, jpeg, png or off")
        if isinstance(self.every_n, bool) or not isinstance(self.every_n, int) or self.every_n < 1:
            raise ConfigError(f"every_nth must be >= 1 (1 = every frame), got {self.every_n!r}")

    def topic(self, image_topic: str) -> str:
        """The recorded topic for ``image_topic`` (``.../compressed`` when compressed)."""
        return image_topic if self.mode in ("raw", "off") else f"{image_topic}/compressed"

    @property
    def msgtype(self) -> str:
        """The recorded message type."""
        return "sensor_msgs/msg/Image" if self.mode in ("raw", "off") else "sensor_msgs/msg/CompressedImage"

    def keep(self, frame_index: int) -> bool:
        """Whether frame ``frame_index`` (0-based within the episode) is recorded."""
        return self.mode != "off" and frame_index % self.every_n == 0

    def compressor(self) -> Compressor | None:
        """``(Image CDR) -> (CompressedImage CDR)`` for the compressed modes, else None."""
        if self.mode not in ("jpeg", "png"):
            return None
        from acorn.bag.images import make_compressor

        return make_compressor(self.mode)  # type: ignore[arg-type]


def parse_image_recording(text: str) -> ImageRecording:
    """The image recording named by ``text`` (the monitor's ``image_recording`` parameter).

    ``raw`` | ``compressed`` (JPEG) | ``compressed:png`` | ``compressed:jpeg`` | ``off`` (or
    ``none``: a bare ``off`` on a ROS command line is read as the YAML boolean false), optionally
    followed by ``,every_nth:N`` (N >= 1); ``every_nth:N`` alone is raw every N-th frame.

    Raises:
        ConfigError: naming the choices.
    """
    parts = [part.strip().lower() for part in text.split(",") if part.strip()]
    mode, every_n = "raw", 1
    formats = {"raw": "raw", "compressed": "jpeg", "compressed:jpeg": "jpeg", "compressed:png": "png",
               "jpeg": "jpeg", "png": "png", "off": "off", "none": "off"}
    seen_mode = seen_every = False
    for part in parts:
        match = re.fullmatch(r"every_nth:(\d+)", part)
        if match and int(match.group(1)) >= 1 and not seen_every:
            every_n, seen_every = int(match.group(1)), True
        elif part in formats and not seen_mode:
            mode, seen_mode = formats[part], True
        else:
            parts = []
            break
    if not parts:
        raise ConfigError(
            f"image recording {text!r} unknown; choose one of: {', '.join(IMAGE_MODES)} "
            "(a mode may be followed by ',every_nth:N')"
        )
    return ImageRecording(mode=mode, every_n=every_n)  # type: ignore[arg-type]


def describe_image_recording(images: ImageRecording) -> str:
    """The text form of an image recording, as :func:`parse_image_recording` reads it."""
    name = {"jpeg": "compressed:jpeg", "png": "compressed:png"}.get(images.mode, images.mode)
    return name if images.every_n == 1 else f"{name},every_nth:{images.every_n}"


def bag_name(policy: str, noise: str, seed: int, episode_id: int) -> str:
    """``<policy>_<noise>_seed<seed>_ep<id>`` with every character outside [A-Za-z0-9.-] as '_'.

    A checkpoint path as the policy gives its last component (``runs/act_acorn`` -> act_acorn).
    """
    policy_label = Path(policy.rstrip("/")).name or policy
    def clean(text: str) -> str:
        return re.sub(r"[^A-Za-z0-9.\-]+", "-", text).strip("-") or "unknown"

    return f"{clean(policy_label)}_{clean(noise)}_seed{seed}_ep{episode_id:04d}"


def check_bag_dir(bag_dir: Path) -> None:
    """Create ``bag_dir`` if needed and prove a file can be written there.

    Raises:
        ConfigError: naming the folder and why (a regular file, no permission, a read-only or
            virtual file system such as /proc).
    """
    if bag_dir.exists() and not bag_dir.is_dir():
        raise ConfigError(f"bag_dir {bag_dir} is a file, not a folder; give a folder to record into")
    try:
        bag_dir.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=bag_dir):
            pass
    except OSError as error:
        raise ConfigError(
            f"bag_dir {bag_dir} is not writable ({error.strerror or error}); give a folder this user can write"
        ) from None


def check_free_space(bag_dir: Path, needed_bytes: int) -> None:
    """Raise :class:`BagError` when ``bag_dir``'s file system has less than ``needed_bytes`` free."""
    free = shutil.disk_usage(bag_dir).free
    if free < needed_bytes:
        raise BagError(
            f"{bag_dir} has {free / 2**20:.1f} MiB free, an episode's bag needs about {needed_bytes / 2**20:.1f} MiB; "
            "free space there or record elsewhere (acorn run --bag-dir)"
        )


def expected_bag_bytes(*, image_size: tuple[int, int], max_steps: int, image_period: int) -> int:
    """A generous size [bytes] of one episode's bag with raw images (what the free-space check asks).

    Measured (``acorn bench monitor``): rendered 480x640 frames take 25-30 kB in zstd chunks and a
    step's other messages ~2 kB; a tenth of the raw frame size and 4 kB per step cover both.
    """
    height, width = image_size
    frames = max_steps // image_period + 1
    return frames * height * width * 3 // 10 + (max_steps + 1) * 4096


def message_losses(metadata: Mapping[str, str]) -> dict[str, tuple[int, int]]:
    """Topic -> (recorded, sent) for every topic whose bag holds fewer messages than were sent."""
    losses: dict[str, tuple[int, int]] = {}
    for key, value in metadata.items():
        if not key.startswith(SENT_PREFIX):
            continue
        topic = key[len(SENT_PREFIX):]
        try:
            sent, recorded = int(value), int(metadata.get(RECORDED_PREFIX + topic, "0"))
        except ValueError:
            continue
        if recorded < sent:
            losses[topic] = (recorded, sent)
    return losses


def describe_losses(losses: Mapping[str, tuple[int, int]]) -> str:
    """``"/acorn/camera/top/image_raw 197/214; ..."`` (recorded/sent), "" when nothing was lost."""
    return "; ".join(f"{topic} {recorded}/{sent}" for topic, (recorded, sent) in sorted(losses.items()))


class Writer(Protocol):
    """What the recorder needs of acorn.bag.BagWriter."""

    metadata: dict[str, str]

    def add_topic(self, name: str, msgtype: str, *, qos_profile_yaml: str | None = None) -> None: ...

    def write(self, topic: str, log_time_ns: int, cdr: bytes) -> None: ...

    def close(self) -> None: ...


WriterFactory = Callable[[Path, dict[str, str]], Writer]


class EpisodeRecorder:
    """Writes the messages of each episode into its own bag under ``bag_dir``.

    Args:
        bag_dir: folder of the bags (created if missing).
        topics: topic name -> message type (``pkg/msg/Name``) of everything recorded.
        image_topic: the raw camera topic (handled by ``images``).
        images: the image recording mode.
        metadata: stored in every bag (policy, noise preset, versions); the episode's id and
            seed, and at the end its outcome, are added.
        writer_factory: ``(path, metadata) -> writer`` (acorn.bag.BagWriter by default).
        buffer_messages: messages held while no bag is open (the reset step racing the event).
        expected_bag_bytes: free space an episode needs (0: no check); a finished bag that was
            larger raises it.
        qos_of: source topic -> its publishers' ``offered_qos_profiles`` YAML, asked when a bag
            opens (the writer's default profile when None or when it returns None).

    Raises:
        ConfigError: ``bag_dir`` cannot take files (:func:`check_bag_dir`).
    """

    def __init__(
        self,
        bag_dir: Path,
        *,
        topics: Mapping[str, str],
        image_topic: str,
        images: ImageRecording,
        metadata: Mapping[str, str],
        writer_factory: WriterFactory | None = None,
        buffer_messages: int = 4096,
        expected_bag_bytes: int = 0,
        qos_of: Callable[[str], str | None] | None = None,
    ) -> None:
        self.bag_dir = Path(bag_dir)
        self._qos_of = qos_of or (lambda topic: None)
        check_bag_dir(self.bag_dir)
        self.expected_bag_bytes = expected_bag_bytes
        self.topics = dict(topics)
        self.image_topic = image_topic
        self.images = images
        self._compressor = images.compressor()
        self.metadata = dict(metadata)
        self._factory = writer_factory or _bag_writer
        self._buffer: deque[tuple[str, int, bytes, int | None]] = deque(maxlen=buffer_messages)
        self._pending: list[tuple[str, int, bytes, int | None]] = []
        self._writer: Writer | None = None
        self._start_ns = 0
        self._end_ns: int | None = None  # stamp of the open episode's end event, once it came
        self._frame_index = 0
        self.current_path: Path | None = None
        self.finished: list[Path] = []
        self.written = 0
        self.bytes_written = 0
        self.failure = ""  # why the current (or last) episode's recording failed; "" when it did not
        self._received: dict[str, int] = {}  # source topic -> messages received for the open episode
        self._sequences: dict[str, tuple[int, int]] = {}  # topic -> (first, last) publication sequence number
        self._sent: dict[str, int] = {}  # topic -> messages sent in the episode (the sim's end event)

    @property
    def is_open(self) -> bool:
        """True while an episode's bag is open."""
        return self._writer is not None

    def received(self, topic: str) -> int:
        """Messages of ``topic`` (as recorded, before ``every_nth`` thinning) in the open bag."""
        return self._received.get(topic, 0)

    def start_episode(self, *, episode_id: int, seed: int, stamp_ns: int, policy: str, noise: str) -> Path:
        """Close any open bag and open the bag of a new episode starting at ``stamp_ns``.

        Raises:
            BagError: the bag exists already (never overwritten), cannot be created, or the folder
                has less free space than an episode's bag needs (:attr:`failure` says why).
        """
        self.close()
        self.failure = ""
        self._received, self._sequences, self._sent = {}, {}, {}
        self._buffer_for(stamp_ns)
        path = self.bag_dir / bag_name(policy, noise, seed, episode_id)
        wall_ns = time.time_ns()
        metadata = {**self.metadata, "episode_id": str(episode_id), "seed": str(seed),
                    "start_stamp_ns": str(stamp_ns), "image_recording": describe_image_recording(self.images),
                    # log times are sim time (from 0 at the node's start); this says when it ran
                    "start_wall_time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(wall_ns // 10**9)),
                    "start_wall_time_ns": str(wall_ns)}
        try:
            self.bag_dir.mkdir(parents=True, exist_ok=True)
            check_free_space(self.bag_dir, self.expected_bag_bytes)
            writer = self._factory(path, metadata)
        except (BagError, OSError) as error:
            self.failure = str(error)
            raise BagError(self.failure) from None
        for name, msgtype in self.topics.items():
            if name == self.image_topic:
                if self.images.mode != "off":
                    writer.add_topic(self.images.topic(name), self.images.msgtype, qos_profile_yaml=self._qos_of(name))
                continue
            writer.add_topic(name, msgtype, qos_profile_yaml=self._qos_of(name))
        self._writer, self._start_ns, self._end_ns, self._frame_index = writer, stamp_ns, None, 0
        self.current_path = path
        for topic, log_time_ns, cdr, sequence in self._pending:
            self._write(topic, log_time_ns, cdr, sequence)
        self._pending = []
        return path

    def _buffer_for(self, stamp_ns: int) -> None:
        """Move the buffered messages of the episode starting at ``stamp_ns`` to ``_pending``."""
        self._pending = sorted((item for item in self._buffer if item[1] >= stamp_ns), key=lambda item: item[1])
        self._buffer.clear()

    def record(self, topic: str, cdr: bytes, *, log_time_ns: int | None = None, sequence: int | None = None) -> None:
        """Record one message (raw CDR) of ``topic``; its stamp is the log time unless given.

        ``sequence``: the publisher's publication sequence number (DDS), when known: the span of
        an episode's numbers is what the publisher sent, for topics the sim does not count.

        Messages stamped before the open episode's start are dropped (a late straggler of the
        previous episode). With no bag open, or stamped after the open episode's end, they are
        buffered for the next episode (its first steps can arrive before its start event while
        the previous bag is still open).
        """
        if topic not in self.topics:
            raise BagError(f"topic {topic} is not recorded; recorded: {', '.join(sorted(self.topics))}")
        stamp = cdr_stamp_ns(cdr) if log_time_ns is None else log_time_ns
        if self._writer is None or (self._end_ns is not None and stamp > self._end_ns):
            self._buffer.append((topic, stamp, bytes(cdr), sequence))
            return
        if stamp < self._start_ns:
            return
        self._write(topic, stamp, cdr, sequence)

    def end_episode(
        self, outcome: Mapping[str, str], *, end_stamp_ns: int | None = None, sent: Mapping[str, int] | None = None
    ) -> None:
        """Store the episode's outcome in the open bag's metadata (closed later by :meth:`close`).

        ``end_stamp_ns``: the end event's stamp (the episode's last observation); messages
        stamped later belong to the next episode and are held for it. ``sent``: topic -> messages
        its publisher sent in the episode (the sim's counts in its end event).
        """
        if self._writer is not None:
            self._writer.metadata.update({f"end_{key}": value for key, value in outcome.items()})
            self._end_ns = end_stamp_ns
            self._sent = dict(sent or {})

    def count_metadata(self) -> dict[str, str]:
        """``sent:<topic>``, ``recorded:<topic>`` and ``lost_messages`` of the open episode so far."""
        sent = {topic: last - first + 1 for topic, (first, last) in self._sequences.items()}
        sent.update(self._sent)
        metadata = {f"{SENT_PREFIX}{topic}": str(count) for topic, count in sorted(sent.items())}
        metadata.update({f"{RECORDED_PREFIX}{topic}": str(self._received.get(topic, 0)) for topic in sorted(sent)})
        metadata[LOST_KEY] = describe_losses(message_losses(metadata))
        return metadata

    def close(self) -> Path | None:
        """Finalise the open bag, if any; return its path.

        Raises:
            BagError: finalising failed (a full disk); :attr:`failure` says why.
        """
        writer, self._writer = self._writer, None
        if writer is None:
            return None
        path = self.current_path
        assert path is not None  # set together with the writer
        self.current_path = None
        writer.metadata.update(self.count_metadata())
        try:
            writer.close()
        except OSError as error:
            self.failure = f"finalising {path} failed: {error}"
            raise BagError(self.failure) from None
        self.finished.append(path)
        if path.is_dir():
            self.expected_bag_bytes = max(self.expected_bag_bytes, sum(f.stat().st_size for f in path.iterdir()))
        return path

    def _write(self, topic: str, log_time_ns: int, cdr: bytes, sequence: int | None = None) -> None:
        assert self._writer is not None  # callers check
        self._received[topic] = self._received.get(topic, 0) + 1
        if sequence is not None:
            first, last = self._sequences.get(topic, (sequence, sequence))
            self._sequences[topic] = (min(first, sequence), max(last, sequence))
        if topic == self.image_topic:
            keep = self.images.keep(self._frame_index)
            self._frame_index += 1
            if not keep:
                return
            if self._compressor is not None:
                cdr = self._compressor(bytes(cdr))
            topic = self.images.topic(topic)
        try:
            self._writer.write(topic, log_time_ns, cdr)
        except OSError as error:
            self._abandon(f"writing {self.current_path} failed: {error}")
        self.written += 1
        self.bytes_written += len(cdr)

    def _abandon(self, reason: str) -> None:
        """Stop recording the open episode after a failed write; raise :class:`BagError` (reason)."""
        writer, self._writer = self._writer, None
        self.failure = reason
        self.current_path = None
        try:
            if writer is not None:
                writer.close()
        except OSError:
            pass  # the bag stays incomplete: the reader says so and it is never scored
        raise BagError(f"{reason}; the rest of this episode is not recorded (free space, or record elsewhere)")


def _bag_writer(path: Path, metadata: dict[str, str]) -> Writer:
    from acorn.bag.writer import BagWriter  # imported lazily: mcap is not needed to plan

    return BagWriter(path, metadata=metadata)
