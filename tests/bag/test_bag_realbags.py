"""Real rosbag2 / MCAP files (shared/fixtures/realbags) read as their README says a careful reader should."""

from __future__ import annotations

from pathlib import Path

import pytest

from acorn.bag import BagReader
from acorn.errors import BagError


def test_plain_rosbag2_directory_decodes_types_known_only_from_its_schemas(realbags: Path) -> None:
    reader = BagReader(realbags / "rosbag2" / "cdr_test")
    counts = {name: topic.message_count for name, topic in reader.topics.items()}
    assert counts == {"/test_topic": 3, "/array_topic": 4}
    arrays = [m.message for m in reader.messages(["/array_topic"])]
    assert len(arrays) == 4 and arrays[0].__msgtype__ == "test_msgs/msg/Arrays"
    assert reader.closed and reader.warnings == []


def test_single_mcap_without_metadata_yaml_lists_its_empty_topics(realbags: Path) -> None:
    reader = BagReader(realbags / "rosbag2" / "only_topics.mcap")
    counts = {name: topic.message_count for name, topic in reader.topics.items()}
    assert counts == {"/parameter_events": 7, "/rosout": 0, "/events/write_split": 0}
    assert list(reader.messages(["/rosout"])) == []
    assert len(list(reader.messages())) == 7


def test_service_event_topics_decode_and_do_not_stop_the_other_topics(realbags: Path) -> None:
    reader = BagReader(realbags / "rosbag2" / "topics_and_services.mcap")
    assert len(list(reader.messages(["/parameter_events"]))) == 7
    events = [m.message for m in reader.messages(["/add_two_ints/_service_event"])]
    assert len(events) == 6
    requests = [e.request[0] for e in events if e.request]
    assert requests and all(hasattr(r, "a") and hasattr(r, "b") for r in requests)


def test_folder_whose_metadata_qos_differs_still_yields_every_message(realbags: Path) -> None:
    # rosbags' AnyReader opened on this folder yields 0 messages; the MCAP data holds 20.
    reader = BagReader(realbags / "rosbag2" / "talker")
    assert reader.metadata_counts == {"/topic": 10, "/rosout": 10, "/parameter_events": 0}
    data = [m.message.data for m in reader.messages(["/topic"])]
    assert data == [f"Hello, world! {i}" for i in range(10)]
    assert len(list(reader.messages())) == 20


def test_split_bag_reads_all_five_files_in_log_time_order(realbags: Path) -> None:
    reader = BagReader(realbags / "rosbag2" / "wbag")
    times = [m.log_time_ns for m in reader.messages(raw=True)]
    assert len(reader.files) == 5
    assert len(times) == 6074 == sum(reader.metadata_counts.values())
    assert times == sorted(times)


def test_chunk_that_was_never_closed_is_a_clear_error_naming_the_file(realbags: Path) -> None:
    path = realbags / "mcap" / "chunk_not_closed.mcap"
    with pytest.raises(BagError, match=rf"{path}: truncated or corrupt MCAP file with nothing readable"):
        BagReader(path)


def test_ros1_mcap_file_is_refused_as_not_a_ros2_bag(realbags: Path) -> None:
    path = realbags / "mcap" / "compressed.mcap"
    with pytest.raises(BagError, match=rf"{path} is a ROS 1 MCAP file"):
        BagReader(path)


def test_our_recorded_qos_has_the_fields_of_a_real_jazzy_recording(realbags: Path) -> None:
    import yaml

    pytest.importorskip("rclpy")
    from acorn import topics
    from acorn_ros.qos import STATE_QOS, offered_qos_yaml

    reader = BagReader(realbags / "rosbag2" / "only_topics.mcap")  # the real rosbag2 recorder's
    (real,) = yaml.safe_load(reader.topics["/rosout"].qos_yaml)
    (ours,) = yaml.safe_load(offered_qos_yaml(topics.JOINT_STATES, [STATE_QOS]))
    assert list(ours) == list(real)
    assert real["depth"] == 0 and ours["depth"] == 1000  # DDS discovery carries no depth; ours is the publisher's
    assert set(ours["deadline"]) == set(real["deadline"]) == {"sec", "nsec"}
