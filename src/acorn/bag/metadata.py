"""rosbag2's ``metadata.yaml``: writing it (version 9, as rosbag2 Jazzy does) and reading it.

``ros2 bag info/play`` need the file; the MCAP data itself is complete without it (rosbag2 also
embeds the same YAML in an MCAP metadata record named ``rosbag2``). Version 9 stores each topic's
``offered_qos_profiles`` as a YAML list; older versions (4-8) as one YAML string: both are read.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import yaml

from acorn.errors import BagError

METADATA_FILE: Final = "metadata.yaml"
METADATA_VERSION: Final = 9  # what rosbag2 Jazzy writes
ROS_DISTRO: Final = "jazzy"

#: libyaml's safe dumper where available: the same text as ``yaml.safe_dump`` (checked on a bag's
#: metadata.yaml) in a fifth of the time (17.1 vs 3.2 ms for a 16-topic metadata.yaml).
_SAFE_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


def dump_yaml(data: Any) -> str:
    """``yaml.safe_dump(data, sort_keys=False)`` with libyaml's dumper where available."""
    return yaml.dump(data, Dumper=_SAFE_DUMPER, sort_keys=False)


def qos_profiles_yaml(profiles: list[dict[str, Any]]) -> str:
    """``offered_qos_profiles`` text of ``profiles`` (mappings shaped as DEFAULT_QOS_PROFILES')."""
    return dump_yaml(profiles).strip()


def duration_entry(nanoseconds: int) -> dict[str, int]:
    """A QoS duration as rosbag2 writes it; rmw's infinite (2**63 - 1 ns) gives sec 9223372036, nsec 854775807."""
    return {"sec": nanoseconds // 10**9, "nsec": nanoseconds % 10**9}


# rclpy's default publisher QoS (reliable, volatile, keep last 10), in the form rosbag2 Jazzy
# writes it; "infinite" durations are written as rmw's RMW_DURATION_INFINITE (sec, nsec).
_INFINITE_NS: Final = 2**63 - 1
DEFAULT_QOS_PROFILES: Final[list[dict[str, Any]]] = [
    {
        "history": "keep_last",
        "depth": 10,
        "reliability": "reliable",
        "durability": "volatile",
        "deadline": duration_entry(_INFINITE_NS),
        "lifespan": duration_entry(_INFINITE_NS),
        "liveliness": "automatic",
        "liveliness_lease_duration": duration_entry(_INFINITE_NS),
        "avoid_ros_namespace_conventions": False,
    }
]
DEFAULT_QOS_YAML: Final = qos_profiles_yaml(DEFAULT_QOS_PROFILES)


@dataclass(frozen=True)
class TopicRecord:
    """One topic as ``metadata.yaml`` lists it."""

    name: str
    msgtype: str
    message_count: int
    qos_yaml: str = ""
    type_hash: str = ""


@dataclass(frozen=True)
class BagMetadata:
    """The parts of ``metadata.yaml`` a reader uses."""

    version: int
    storage_identifier: str
    relative_file_paths: list[str]
    message_count: int
    topics: list[TopicRecord]
    custom_data: dict[str, str] = field(default_factory=dict)


#: libyaml's safe loader when PyYAML was built with it (QoS texts make pure-Python parsing the
#: slowest part of opening a bag), the pure-Python safe loader otherwise.
_SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def load_yaml(text: str) -> Any:
    """``yaml.safe_load`` with libyaml's loader where available (same result, several times faster)."""
    return yaml.load(text, Loader=_SAFE_LOADER)  # noqa: S506 - a safe loader


def parse_qos_yaml(text: str, *, what: str) -> list[dict[str, Any]]:
    """Parse an ``offered_qos_profiles`` YAML string into a list of profile dicts.

    Raises:
        BagError: the text is not YAML or not a list of mappings (``what`` names the source).
    """
    if not text.strip():
        return []
    try:
        profiles = load_yaml(text)
    except yaml.YAMLError as error:
        raise BagError(f"{what}: offered_qos_profiles is not valid YAML: {error}") from None
    if not isinstance(profiles, list) or not all(isinstance(p, dict) for p in profiles):
        raise BagError(f"{what}: offered_qos_profiles must be a YAML list of QoS mappings")
    return profiles


def render_metadata(
    *,
    mcap_name: str,
    topics: list[TopicRecord],
    start_ns: int,
    end_ns: int,
    custom_data: dict[str, str],
) -> str:
    """The text of a version-9 ``metadata.yaml`` for one MCAP file with zstd chunks."""
    count = sum(topic.message_count for topic in topics)
    start = start_ns if count else 0
    duration = max(0, end_ns - start_ns) if count else 0
    info = {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": topic.name,
                    "type": topic.msgtype,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": parse_qos_yaml(topic.qos_yaml, what=topic.name),
                    "type_description_hash": topic.type_hash,
                },
                "message_count": topic.message_count,
            }
            for topic in topics
        ],
        # Chunk compression is inside the MCAP file ("storage" compression in rosbag2 terms),
        # which rosbag2 records as empty file/message compression.
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [mcap_name],
        "files": [
            {
                "path": mcap_name,
                "starting_time": {"nanoseconds_since_epoch": start},
                "duration": {"nanoseconds": duration},
                "message_count": count,
            }
        ],
        "custom_data": dict(custom_data) or None,
        "ros_distro": ROS_DISTRO,
    }
    return dump_yaml({"rosbag2_bagfile_information": info})


def write_metadata(directory: Path, text: str) -> None:
    """Write ``metadata.yaml`` atomically (temporary file, fsync, rename)."""
    target = directory / METADATA_FILE
    temporary = directory / (METADATA_FILE + ".tmp")
    with temporary.open("w", encoding="utf-8") as stream:
        stream.write(text)
        stream.flush()
        os.fsync(stream.fileno())
    temporary.replace(target)


def read_metadata(path: Path) -> BagMetadata:
    """Read a ``metadata.yaml`` of any rosbag2 version (4-9).

    Raises:
        BagError: unreadable, not YAML, or missing the keys every version has.
    """
    try:
        document = load_yaml(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as error:
        raise BagError(f"{path}: cannot read rosbag2 metadata: {error}") from None
    info = document.get("rosbag2_bagfile_information") if isinstance(document, dict) else None
    if not isinstance(info, dict):
        raise BagError(f"{path}: not a rosbag2 metadata file (no 'rosbag2_bagfile_information')")
    try:
        topics = []
        for entry in info.get("topics_with_message_count") or []:
            meta = entry["topic_metadata"]
            qos = meta.get("offered_qos_profiles", "")
            qos_yaml = qos if isinstance(qos, str) else dump_yaml(qos)
            topics.append(
                TopicRecord(
                    name=str(meta["name"]),
                    msgtype=str(meta["type"]),
                    message_count=int(entry.get("message_count", 0)),
                    qos_yaml=qos_yaml.strip(),
                    type_hash=str(meta.get("type_description_hash", "") or ""),
                )
            )
        custom = info.get("custom_data") or {}
        return BagMetadata(
            version=int(info["version"]),
            storage_identifier=str(info.get("storage_identifier", "")),
            relative_file_paths=[str(p) for p in info.get("relative_file_paths") or []],
            message_count=int(info.get("message_count", 0)),
            topics=topics,
            custom_data={str(k): str(v) for k, v in dict(custom).items()},
        )
    except (KeyError, TypeError, ValueError) as error:
        raise BagError(f"{path}: malformed rosbag2 metadata ({error!r})") from None
