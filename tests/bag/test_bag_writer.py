"""BagWriter: a rosbag2 MCAP directory that real tools accept."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader

from acorn.bag import BagWriter
from acorn.bag import messages as m
from acorn.errors import BagError


def _joint_state(t: int) -> bytes:
    return m.joint_state(t, [f"j{i}" for i in range(14)], np.full(14, t * 1e-9))


def test_writer_refuses_to_overwrite_an_existing_bag(tmp_path: Path) -> None:
    (tmp_path / "bag").mkdir()
    with pytest.raises(BagError, match="bag exists already, not overwriting"):
        BagWriter(tmp_path / "bag", metadata={})


def test_unknown_message_type_is_refused_with_the_type_named(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "bag", metadata={}) as bag, pytest.raises(BagError, match="nope/msg/Thing"):
        bag.add_topic("/x", "nope/msg/Thing")


def test_writing_to_a_topic_not_added_is_refused(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "bag", metadata={}) as bag, pytest.raises(BagError, match="add_topic"):
        bag.write("/x", 0, b"\x00\x01\x00\x00")


def test_non_string_metadata_is_refused(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="str to str"):
        BagWriter(tmp_path / "bag", metadata={"seed": 3})  # type: ignore[dict-item]


def test_metadata_yaml_is_rosbag2_version_9_with_counts_and_custom_data(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "bag", metadata={"policy": "expert"}) as bag:
        bag.add_topic("/js", "sensor_msgs/msg/JointState")
        bag.add_topic("/empty", "std_msgs/msg/String")
        for step in range(5):
            bag.write("/js", 1_000 + step * 20_000_000, _joint_state(step))
    info = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["bag_0.mcap"]
    assert info["message_count"] == 5
    assert info["starting_time"]["nanoseconds_since_epoch"] == 1_000
    assert info["duration"]["nanoseconds"] == 4 * 20_000_000
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
    assert counts == {"/js": 5, "/empty": 0}
    assert info["custom_data"] == {"policy": "expert"}


def test_mcap_file_has_ros2_profile_ros2msg_schemas_and_zstd_chunks(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "bag", metadata={}) as bag:
        bag.add_topic("/js", "sensor_msgs/msg/JointState")
        bag.write("/js", 5, _joint_state(0))
    with (tmp_path / "bag" / "bag_0.mcap").open("rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert reader.get_header().profile == "ros2"
        assert summary is not None
        (schema,) = summary.schemas.values()
        (channel,) = summary.channels.values()
        assert (schema.name, schema.encoding) == ("sensor_msgs/msg/JointState", "ros2msg")
        assert b"MSG: std_msgs/Header" in schema.data
        assert channel.message_encoding == "cdr" and "offered_qos_profiles" in channel.metadata
        assert {c.compression for c in summary.chunk_indexes} == {"zstd"}


def test_chunks_span_at_most_half_a_second_of_log_time(tmp_path: Path) -> None:
    with BagWriter(tmp_path / "bag", metadata={}) as bag:
        bag.add_topic("/js", "sensor_msgs/msg/JointState")
        for step in range(200):  # 4 s at 50 Hz
            bag.write("/js", step * 20_000_000, _joint_state(step))
    with (tmp_path / "bag" / "bag_0.mcap").open("rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None
    spans = [c.message_end_time - c.message_start_time for c in summary.chunk_indexes]
    assert len(spans) >= 8
    assert max(spans) <= 500_000_000


def test_writing_after_close_is_refused(tmp_path: Path) -> None:
    bag = BagWriter(tmp_path / "bag", metadata={})
    bag.add_topic("/js", "sensor_msgs/msg/JointState")
    bag.close()
    with pytest.raises(BagError, match="closed"):
        bag.write("/js", 0, _joint_state(0))
