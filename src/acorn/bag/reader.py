# Over 400 lines: one MCAP reader with its recovery paths (a torn chunk, an unindexed file, undeclared
# channels) beside the happy path they fall back from.
"""BagReader: read our bags, plain rosbag2 MCAP directories and single ``.mcap`` files.

A careful reader, written against real files (``shared/fixtures/realbags``):

- The MCAP data is read directly; ``metadata.yaml`` only supplies the file list, the custom
  metadata and message counts to check against. (rosbags' AnyReader matches MCAP channels to
  ``metadata.yaml`` topics including their QoS, and silently yields no messages where the two
  QoS texts differ; the counts check here would name such a bag.)
- A file with a summary is read through its index, in log-time order. A file without one (the
  writer died: ``kill -9``, power loss) is read as a stream up to the last complete record: every
  complete chunk is recovered and the reader says the bag was not closed.
- Messages are decoded with types built from the schemas embedded in the bag (nothing has to be
  installed), including rosbag2 service-event schemas. A topic whose schema cannot be parsed
  only fails when it is asked for, with a message naming file, topic and reason.
- A truncated or corrupt file with nothing readable, a ROS 1 MCAP file, a missing path: a
  :class:`~acorn.errors.BagError` naming the file.
- Messages on a channel id that no channel record declares (a writer bug; the mcap repository's
  ``zstd_chunk_with_padding.mcap`` has them) cannot be attributed to a topic: they are counted
  and named in :attr:`BagReader.warnings`, never dropped without a word.
"""

from __future__ import annotations

import heapq
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any, NamedTuple, Self

import yaml
from mcap.reader import SeekingReader
from mcap.records import Channel, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader

from acorn.bag.metadata import METADATA_FILE, BagMetadata, load_yaml, read_metadata
from acorn.bag.schemas import decoder_type_name, empty_typestore, register_schema
from acorn.bag.writer import ACORN_METADATA_RECORD
from acorn.errors import BagError

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

_MAGIC = b"\x89MCAP0\r\n"


class BagMessage(NamedTuple):
    """One message: ``(topic, msgtype, log_time_ns, message)``.

    ``message`` is the decoded message (a rosbags dataclass: fields as in the ``.msg`` file,
    primitive arrays as numpy arrays) or the raw CDR bytes when read with ``raw=True``.
    """

    topic: str
    msgtype: str
    log_time_ns: int
    message: Any


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag."""

    name: str
    msgtype: str
    message_count: int  # in the MCAP files (complete chunks only, for a bag not closed)
    qos_yaml: str  # offered_qos_profiles as recorded ("" when unknown)
    problem: str = ""  # why its messages cannot be decoded ("" when they can)


@dataclass
class _McapFile:
    path: Path
    closed: bool = False
    profile: str = ""
    library: str = ""
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    counts: dict[int, int] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    problem: str = ""  # why reading stopped early ("" when the file ended properly)

    @property
    def orphans(self) -> dict[int, int]:
        """Channel id -> messages, for messages on channels no channel record declares."""
        return {cid: count for cid, count in self.counts.items() if cid not in self.channels}


def _stream_records(handle: Any, size: int) -> Iterator[Any]:
    """MCAP records in file order; raises at the first incomplete or corrupt record."""
    reader = StreamReader(handle, validate_crcs=True, record_size_limit=max(size, 1))
    yield from reader.records


def _scan_stream(entry: _McapFile, size: int) -> None:
    """Index a file by reading it as a stream (no summary): every complete record counts."""
    with entry.path.open("rb") as handle:
        records = _stream_records(handle, size)
        while True:
            try:
                record = next(records)
            except StopIteration:
                break
            except Exception as error:  # EndOfFile, bad length, CRC or zstd errors, ...
                entry.problem = _describe_stop(error, handle.tell(), size)
                break
            if isinstance(record, Header):
                entry.profile, entry.library = record.profile, record.library
            elif isinstance(record, Schema):
                entry.schemas[record.id] = record
            elif isinstance(record, Channel):
                entry.channels[record.id] = record
            elif isinstance(record, Message):
                entry.counts[record.channel_id] = entry.counts.get(record.channel_id, 0) + 1
            elif isinstance(record, Metadata):
                entry.metadata[record.name] = dict(record.metadata)
            elif isinstance(record, Footer):
                entry.closed = True


def _describe_stop(error: Exception, offset: int, size: int) -> str:
    kind = type(error).__name__
    if offset >= size and kind == "EndOfFile":
        return f"the file ends without an MCAP footer (at byte {size})"
    text = str(error).strip() or kind
    return f"reading stopped at byte {offset} of {size}: {text}"


def _index_file(path: Path) -> _McapFile:
    """Read a file's header, schemas, channels, counts and metadata records."""
    entry = _McapFile(path)
    try:
        size = path.stat().st_size
        with path.open("rb") as handle:
            magic = handle.read(8)
            tail = b""
            if size >= 16:
                handle.seek(size - 8)
                tail = handle.read(8)
    except OSError as error:
        raise BagError(f"cannot read {path}: {error}") from None
    if magic != _MAGIC:
        raise BagError(
            f"{path} is not an MCAP file (it starts with {magic!r}; MCAP files start with "
            f"{_MAGIC!r}); acorn reads rosbag2 bags in MCAP storage"
        )
    if tail == _MAGIC:
        try:
            with path.open("rb") as handle:
                reader = SeekingReader(handle, validate_crcs=True)
                header = reader.get_header()
                summary = reader.get_summary()
                if summary is not None and summary.statistics is not None:
                    entry.closed = True
                    entry.profile, entry.library = header.profile, header.library
                    entry.schemas = dict(summary.schemas)
                    entry.channels = dict(summary.channels)
                    entry.counts = dict(summary.statistics.channel_message_counts)
                    for record in reader.iter_metadata():
                        entry.metadata[record.name] = dict(record.metadata)
                    return entry
        except Exception:  # a damaged summary: fall back to reading the data section
            entry = _McapFile(path)
    _scan_stream(entry, size)
    return entry


def _check_ros2(entry: _McapFile) -> None:
    if not entry.channels and not entry.closed:
        raise BagError(
            f"{entry.path}: truncated or corrupt MCAP file with nothing readable "
            f"({entry.problem or 'no complete chunk'}); re-record the bag or delete the file"
        )
    encodings = sorted({channel.message_encoding for channel in entry.channels.values()})
    if entry.profile == "ros1" or "ros1" in encodings:
        raise BagError(
            f"{entry.path} is a ROS 1 MCAP file (profile {entry.profile!r}, message encodings "
            f"{encodings}); acorn reads ROS 2 bags (profile 'ros2', cdr messages)"
        )
    foreign = [e for e in encodings if e != "cdr"]
    if foreign:
        raise BagError(
            f"{entry.path} is not a ROS 2 bag: message encodings {foreign} (ROS 2 uses 'cdr')"
        )


def _resolve_files(path: Path) -> tuple[list[Path], BagMetadata | None, list[str]]:
    """The MCAP files of a bag path, its metadata.yaml (if any) and warnings."""
    warnings: list[str] = []
    if not path.exists():
        raise BagError(f"{path} does not exist; pass a bag directory or an .mcap file")
    if path.is_file():
        return [path], None, warnings
    metadata_path = path / METADATA_FILE
    found = sorted(path.glob("*.mcap"))
    if not metadata_path.exists():
        if not found:
            raise BagError(f"{path} is not a rosbag2 bag: no {METADATA_FILE} and no .mcap file")
        warnings.append(
            f"{path} has no {METADATA_FILE} (the recorder did not close the bag); reading "
            f"{', '.join(p.name for p in found)}"
        )
        return found, None, warnings
    metadata = read_metadata(metadata_path)
    if metadata.storage_identifier not in ("mcap", ""):
        raise BagError(
            f"{metadata_path}: storage {metadata.storage_identifier!r}; acorn reads MCAP bags "
            "(convert with: ros2 bag convert, or record with -s mcap)"
        )
    files = [path / Path(name).name for name in metadata.relative_file_paths]
    missing = [p.name for p in files if not p.exists()]
    if missing:
        raise BagError(f"{path}: files listed in {METADATA_FILE} are missing: {missing}")
    if not files:
        files = found
    return files, metadata, warnings


@lru_cache(maxsize=16)
def _typestore_of(schemas: tuple[tuple[str, str, bytes], ...]) -> tuple[Typestore, dict[tuple[str, bytes], str]]:
    """A typestore with ``schemas`` (name, encoding, text) registered in order, and for each
    (name, text) why it could not be registered ("" when it was).

    Cached: the bags of one stack embed the same schemas, and building the typestore (rosbags
    generates and compiles code per type) was 40 of the 136 CPU-ms of reading a 210-step bag. A
    reader only deserializes with it; nothing registers into it afterwards.
    """
    store = empty_typestore()
    reasons: dict[tuple[str, bytes], str] = {}
    for name, encoding, data in schemas:
        if (name, data) in reasons:
            continue
        try:
            register_schema(store, name, encoding, data)
            reasons[(name, data)] = ""
        except BagError as error:
            reasons[(name, data)] = str(error)
    return store, reasons


class BagReader:
    """Read a rosbag2 MCAP bag (directory or single ``.mcap`` file).

    Args:
        path: a bag directory (with or without ``metadata.yaml``) or one ``.mcap`` file.

    Raises:
        BagError: missing path, not MCAP, not ROS 2, or a file with nothing readable.

    Attributes:
        path: the path given.
        files: the MCAP files, in bag order.
        closed: True when every file was closed properly (summary and footer present).
        metadata: the custom metadata (our ``acorn`` record, rosbag2 ``custom_data``).
        topics: topic name -> :class:`TopicInfo`.
        warnings: what a careful reader noticed (not closed, truncated, counts that differ).
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.files, yaml_metadata, self.warnings = _resolve_files(self.path)
        self._entries = [_index_file(p) for p in self.files]
        for entry in self._entries:
            _check_ros2(entry)
            if entry.problem:
                self.warnings.append(f"{entry.path} was not closed: {entry.problem}")
            elif not entry.closed:
                self.warnings.append(f"{entry.path} was not closed (no summary)")
            for channel_id, count in sorted(entry.orphans.items()):
                self.warnings.append(
                    f"{entry.path}: {count} message(s) on channel id {channel_id}, which no channel record "
                    "declares: they belong to no topic and are not read (the writer did not declare the channel)"
                )
        self.closed = all(entry.closed for entry in self._entries)
        self.metadata = self._collect_metadata(yaml_metadata)
        self._store, self._schema_problems = self._register_schemas()
        self.topics = self._collect_topics(yaml_metadata)
        self.metadata_counts = (
            {t.name: t.message_count for t in yaml_metadata.topics} if yaml_metadata else {}
        )
        self._check_counts()

    # -- context manager (the reader holds no open files between calls) -----------------------
    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        return None

    # -- indexing helpers ---------------------------------------------------------------------
    def _collect_metadata(self, yaml_metadata: BagMetadata | None) -> dict[str, str]:
        merged: dict[str, str] = {}
        for entry in self._entries:
            merged.update(entry.metadata.get(ACORN_METADATA_RECORD, {}))
            serialized = entry.metadata.get("rosbag2", {}).get("serialized_metadata")
            if serialized:
                try:
                    custom = (load_yaml(serialized) or {}).get("custom_data") or {}
                    merged.update({str(k): str(v) for k, v in dict(custom).items()})
                except (yaml.YAMLError, AttributeError, TypeError, ValueError):
                    self.warnings.append(f"{entry.path}: unreadable 'rosbag2' metadata record")
        if yaml_metadata is not None:
            merged.update(yaml_metadata.custom_data)
        return merged

    def _register_schemas(self) -> tuple[Typestore, dict[tuple[int, int], str]]:
        """A typestore of the bag's embedded schemas, and why a schema could not be registered
        ((file index, schema id) -> reason)."""
        schemas = tuple(
            (schema.name, schema.encoding, bytes(schema.data))
            for entry in self._entries for schema in entry.schemas.values()
        )
        store, reasons = _typestore_of(schemas)
        problems = {}
        for index, entry in enumerate(self._entries):
            for schema_id, schema in entry.schemas.items():
                reason = reasons[(schema.name, bytes(schema.data))]
                if reason:
                    problems[(index, schema_id)] = reason
        return store, problems

    def _collect_topics(self, yaml_metadata: BagMetadata | None) -> dict[str, TopicInfo]:
        counts: dict[str, int] = {}
        info: dict[str, tuple[str, str, str]] = {}
        for index, entry in enumerate(self._entries):
            for channel_id, channel in entry.channels.items():
                schema = entry.schemas.get(channel.schema_id)
                msgtype = schema.name if schema is not None else ""
                problem = (
                    "the channel has no schema"
                    if schema is None
                    else self._schema_problems.get((index, channel.schema_id), "")
                )
                previous = info.get(channel.topic)
                if previous is not None and previous[0] != msgtype:
                    self.warnings.append(
                        f"{entry.path}: topic {channel.topic} has types {previous[0]} and "
                        f"{msgtype}; reporting {previous[0]}"
                    )
                if previous is None or (problem and not previous[2]):
                    qos = channel.metadata.get("offered_qos_profiles", "")
                    info[channel.topic] = (previous[0] if previous else msgtype, qos, problem)
                counts[channel.topic] = counts.get(channel.topic, 0) + entry.counts.get(
                    channel_id, 0
                )
        topics = {
            name: TopicInfo(name, msgtype, counts[name], qos, problem)
            for name, (msgtype, qos, problem) in info.items()
        }
        for record in yaml_metadata.topics if yaml_metadata else []:
            if record.name not in topics:
                problem = "listed in metadata.yaml but no MCAP channel"
                topics[record.name] = TopicInfo(record.name, record.msgtype, 0, record.qos_yaml, problem)
        return topics

    def _check_counts(self) -> None:
        for name, expected in self.metadata_counts.items():
            found = self.topics[name].message_count if name in self.topics else 0
            if found != expected and (self.closed or found > expected):
                self.warnings.append(
                    f"{self.path}: metadata.yaml lists {expected} messages on {name}, the MCAP "
                    f"data holds {found}; trusting the MCAP data"
                )
            elif found < expected:
                self.warnings.append(
                    f"{self.path}: {expected - found} of {expected} messages on {name} are lost "
                    "(bag not closed)"
                )

    # -- reading ------------------------------------------------------------------------------
    @property
    def message_count(self) -> int:
        """All messages readable in the MCAP data."""
        return sum(topic.message_count for topic in self.topics.values())

    def messages(
        self, topics: Iterable[str] | None = None, *, raw: bool = False
    ) -> Iterator[BagMessage]:
        """Messages of the requested topics (all when None), in log-time order.

        Args:
            topics: topic names; each must be in :attr:`topics`.
            raw: yield the CDR bytes instead of decoded messages.

        Raises:
            BagError: a requested topic is not in the bag, or (unless ``raw``) its schema
                cannot be decoded; a file changed or became unreadable while reading.
        """
        wanted = set(self.topics) if topics is None else set(topics)
        missing = sorted(wanted - set(self.topics))
        if missing:
            available = ", ".join(sorted(self.topics)) or "none"
            raise BagError(f"{self.path}: no topic {', '.join(missing)}; topics: {available}")
        if not raw:
            broken = {n: self.topics[n].problem for n in wanted if self.topics[n].problem}
            if topics is not None and broken:
                details = "; ".join(f"{n}: {why}" for n, why in sorted(broken.items()))
                raise BagError(f"{self.path}: cannot decode {details}")
            wanted -= set(broken)  # topics=None: skip what cannot be decoded, read the rest
        return self._iterate(wanted, raw)  # checks above run now, not at the first next()

    def _iterate(self, wanted: set[str], raw: bool) -> Iterator[BagMessage]:
        streams = [self._file_messages(index, wanted, raw) for index in range(len(self._entries))]
        merged = streams[0] if len(streams) == 1 else heapq.merge(*streams, key=lambda m: m.log_time_ns)
        counts = dict.fromkeys(wanted, 0)
        for message in merged:
            counts[message.topic] += 1
            yield message
        # Never a silent shortfall: what was read must be what the index (or scan) counted.
        short = {n: c for n, c in counts.items() if c != self.topics[n].message_count}
        if short:
            details = ", ".join(f"{n}: {c} of {self.topics[n].message_count}" for n, c in sorted(short.items()))
            raise BagError(f"{self.path}: message counts read differ from what the bag holds ({details})")

    def _file_messages(self, index: int, wanted: set[str], raw: bool) -> Iterator[BagMessage]:
        entry = self._entries[index]
        channel_ids = {cid for cid, ch in entry.channels.items() if ch.topic in wanted}
        if not channel_ids:
            return
        try:
            with entry.path.open("rb") as handle:
                # mcap's indexed reader fails on a message of an undeclared channel: read those as a stream.
                if entry.closed and not entry.problem and not entry.orphans:
                    reader = SeekingReader(handle, validate_crcs=True)
                    topic_names = sorted({entry.channels[c].topic for c in channel_ids})
                    for schema, channel, message in reader.iter_messages(
                        topics=topic_names, log_time_order=True
                    ):
                        yield self._message(entry, schema, channel, message, raw)
                    return
                size = entry.path.stat().st_size
                channels: dict[int, Channel] = {}
                schemas: dict[int, Schema] = {}
                records = _stream_records(handle, size)
                while True:
                    try:
                        record = next(records)
                    except StopIteration:
                        return
                    except Exception:  # the incomplete tail, recorded in entry.problem
                        return
                    if isinstance(record, Schema):
                        schemas[record.id] = record
                    elif isinstance(record, Channel):
                        channels[record.id] = record
                    elif isinstance(record, Message) and record.channel_id in channel_ids:
                        channel = channels[record.channel_id]
                        yield self._message(entry, schemas.get(channel.schema_id), channel, record, raw)
        except BagError:
            raise
        except Exception as error:
            raise BagError(f"{entry.path}: cannot read messages: {error}") from None

    def _message(
        self, entry: _McapFile, schema: Schema | None, channel: Channel, message: Message, raw: bool
    ) -> BagMessage:
        msgtype = schema.name if schema is not None else ""
        if raw:
            return BagMessage(channel.topic, msgtype, message.log_time, bytes(message.data))
        return self.decode(BagMessage(channel.topic, msgtype, message.log_time, message.data), entry.path)

    def decode(self, message: BagMessage, where: Path | None = None) -> BagMessage:
        """``message`` (raw, from :meth:`messages`) with its CDR bytes decoded.

        Raises:
            BagError: the bytes do not decode as the message's type.
        """
        try:
            decoded = self._store.deserialize_cdr(message.message, decoder_type_name(message.msgtype))
        except Exception as error:
            raise BagError(
                f"{where or self.path}: message on {message.topic} at {message.log_time_ns} ns does not "
                f"decode as {message.msgtype}: {error}"
            ) from None
        return BagMessage(message.topic, message.msgtype, message.log_time_ns, decoded)

    def __repr__(self) -> str:
        state = "closed" if self.closed else "NOT closed"
        return (
            f"BagReader({str(self.path)!r}: {len(self.files)} file(s), {len(self.topics)} "
            f"topics, {self.message_count} messages, {state})"
        )
