import struct
from pathlib import Path

import pytest

import numpy as np

from acorn.bag import messages
from acorn.deploy.recording import (
    EpisodeRecorder,
    bag_name,
    cdr_stamp_ns,
    describe_image_recording,
    parse_image_recording,
)
from acorn.errors import BagError, ConfigError

IMAGE = "/acorn/camera/top/image_raw"
JOINTS = "/acorn/joint_states"
TOPICS = {IMAGE: "sensor_msgs/msg/Image", JOINTS: "sensor_msgs/msg/JointState"}


def cdr(stamp_ns: int, payload: bytes = b"") -> bytes:
    seconds, nanoseconds = divmod(stamp_ns, 1_000_000_000)
    return b"\x00\x01\x00\x00" + struct.pack("<iI", seconds, nanoseconds) + payload


class FakeWriter:
    def __init__(self, path: Path, metadata: dict[str, str]) -> None:
        self.path, self.metadata = path, metadata
        self.topics: dict[str, str] = {}
        self.messages: list[tuple[str, int, bytes]] = []
        self.closed = False

    def add_topic(self, name: str, msgtype: str) -> None:
        self.topics[name] = msgtype

    def write(self, topic: str, log_time_ns: int, data: bytes) -> None:
        self.messages.append((topic, log_time_ns, data))

    def close(self) -> None:
        self.closed = True


def recorder(tmp_path: Path, images: str = "raw", **kwargs) -> tuple[EpisodeRecorder, list[FakeWriter]]:
    writers: list[FakeWriter] = []

    def factory(path: Path, metadata: dict[str, str]) -> FakeWriter:
        writers.append(FakeWriter(path, metadata))
        return writers[-1]

    rec = EpisodeRecorder(tmp_path, topics=TOPICS, image_topic=IMAGE, images=parse_image_recording(images),
                          metadata={"policy": "expert"}, writer_factory=factory, **kwargs)
    return rec, writers


def test_stamp_is_read_from_the_cdr_header():
    assert cdr_stamp_ns(cdr(3_020_000_000)) == 3_020_000_000


def test_short_cdr_is_refused():
    with pytest.raises(BagError, match="too short"):
        cdr_stamp_ns(b"\x00\x01\x00\x00")


@pytest.mark.parametrize("text, mode, every_n", [
    ("raw", "raw", 1), ("OFF", "off", 1), ("every_nth:5", "raw", 5), ("compressed", "jpeg", 1),
    ("compressed:png,every_nth:2", "png", 2),
])
def test_image_recording_modes_parse(text, mode, every_n):
    images = parse_image_recording(text)
    assert (images.mode, images.every_n) == (mode, every_n)
    assert parse_image_recording(describe_image_recording(images)) == images


@pytest.mark.parametrize("bad", ["every_nth:0", "every_nth", "gif", "raw,off"])
def test_unknown_image_recording_is_refused_with_the_choices(bad):
    with pytest.raises(ConfigError, match="raw, compressed, compressed:png, every_nth:N, off"):
        parse_image_recording(bad)


def test_bag_name_uses_policy_folder_name_noise_seed_and_episode():
    assert bag_name("runs/act acorn/", "heavy", 7, 3) == "act-acorn_heavy_seed7_ep0003"


def test_messages_are_written_with_their_stamp_as_log_time(tmp_path):
    rec, writers = recorder(tmp_path)
    rec.start_episode(episode_id=0, seed=5, stamp_ns=0, policy="expert", noise="none")
    rec.record(JOINTS, cdr(20_000_000, b"x"))
    assert writers[0].messages == [(JOINTS, 20_000_000, cdr(20_000_000, b"x"))]
    assert writers[0].metadata["seed"] == "5"


def test_messages_before_the_start_event_with_a_later_stamp_are_kept(tmp_path):
    rec, writers = recorder(tmp_path)
    rec.record(JOINTS, cdr(980_000_000))  # previous episode's straggler
    rec.record(JOINTS, cdr(1_000_000_000))  # the reset observation, ahead of the event
    rec.start_episode(episode_id=1, seed=0, stamp_ns=1_000_000_000, policy="expert", noise="none")
    assert [m[1] for m in writers[0].messages] == [1_000_000_000]


def test_every_nth_keeps_every_nth_frame_from_the_episode_start(tmp_path):
    rec, writers = recorder(tmp_path, "every_nth:3")
    rec.start_episode(episode_id=0, seed=0, stamp_ns=0, policy="p", noise="n")
    for step in range(7):
        rec.record(IMAGE, cdr(step * 20_000_000))
    assert [m[1] // 20_000_000 for m in writers[0].messages] == [0, 3, 6]


def test_images_off_adds_no_image_topic_and_writes_none(tmp_path):
    rec, writers = recorder(tmp_path, "off")
    rec.start_episode(episode_id=0, seed=0, stamp_ns=0, policy="p", noise="n")
    rec.record(IMAGE, cdr(0))
    assert IMAGE not in writers[0].topics and writers[0].messages == []


def test_compressed_images_go_to_the_compressed_topic_with_their_stamp(tmp_path):
    rec, writers = recorder(tmp_path, "compressed:png")
    rec.start_episode(episode_id=0, seed=0, stamp_ns=0, policy="p", noise="n")
    pixels = np.random.default_rng(0).integers(0, 255, size=(8, 12, 3), dtype=np.uint8)
    rec.record(IMAGE, messages.image(40_000_000, pixels))
    topic, log_time, data = writers[0].messages[0]
    assert writers[0].topics[IMAGE + "/compressed"] == "sensor_msgs/msg/CompressedImage"
    assert (topic, log_time, cdr_stamp_ns(data)) == (IMAGE + "/compressed", 40_000_000, 40_000_000)


def test_next_start_closes_the_previous_bag_with_its_outcome(tmp_path):
    rec, writers = recorder(tmp_path)
    rec.start_episode(episode_id=0, seed=0, stamp_ns=0, policy="p", noise="n")
    rec.end_episode({"success": "true"})
    rec.start_episode(episode_id=1, seed=1, stamp_ns=10, policy="p", noise="n")
    assert writers[0].closed and writers[0].metadata["end_success"] == "true"
    assert not writers[1].closed
    assert rec.finished == [tmp_path / "p_n_seed0_ep0000"]


def test_next_episodes_first_steps_arriving_before_its_start_go_to_its_bag_not_the_ended_one(tmp_path):
    rec, writers = recorder(tmp_path)
    rec.start_episode(episode_id=0, seed=0, stamp_ns=0, policy="p", noise="n")
    rec.record(JOINTS, cdr(20_000_000))
    rec.end_episode({"success": "false"}, end_stamp_ns=40_000_000)
    rec.record(JOINTS, cdr(40_000_000))  # the ended episode's final observation: still its own
    rec.record(JOINTS, cdr(60_000_000))  # the next reset observation, ahead of its start event
    rec.start_episode(episode_id=1, seed=1, stamp_ns=60_000_000, policy="p", noise="n")
    assert [m[1] for m in writers[0].messages] == [20_000_000, 40_000_000]
    assert [m[1] for m in writers[1].messages] == [60_000_000]


def test_unrecorded_topic_is_refused(tmp_path):
    rec, _ = recorder(tmp_path)
    with pytest.raises(BagError, match="not recorded"):
        rec.record("/other", cdr(0))
