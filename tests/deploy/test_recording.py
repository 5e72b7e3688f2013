import struct
from pathlib import Path

import numpy as np
import pytest

from acorn.bag import messages
from acorn.deploy.recording import (
    EpisodeRecorder,
    bag_name,
    cdr_stamp_ns,
    describe_image_recording,
    expected_bag_bytes,
    message_losses,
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
        self.qos: dict[str, str | None] = {}
        self.messages: list[tuple[str, int, bytes]] = []
        self.closed = False

    def add_topic(self, name: str, msgtype: str, *, qos_profile_yaml: str | None = None) -> None:
        self.topics[name] = msgtype
        self.qos[name] = qos_profile_yaml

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


# -- nothing lost silently: unwritable folders, full disks, message counts --------------------


def real_recorder(bag_dir: Path, **kwargs) -> EpisodeRecorder:
    return EpisodeRecorder(bag_dir, topics=TOPICS, image_topic=IMAGE, images=parse_image_recording("raw"),
                           metadata={"policy": "expert"}, **kwargs)


def joints(stamp_ns: int) -> bytes:
    return messages.joint_state(stamp_ns, ["j"], np.zeros(1))


def test_a_bag_dir_that_is_a_regular_file_is_refused_at_construction(tmp_path):
    (tmp_path / "bags").write_text("")
    with pytest.raises(ConfigError, match=r"bag_dir .*bags is a file, not a folder; give a folder"):
        real_recorder(tmp_path / "bags")


def test_a_bag_dir_under_proc_is_refused_at_construction():
    with pytest.raises(ConfigError, match=r"bag_dir /proc/acorn-bags is not writable \(.*\); give a folder"):
        real_recorder(Path("/proc/acorn-bags"))


def test_an_episode_is_refused_when_the_folder_lacks_the_expected_bag_size(small_disk):
    rec = real_recorder(small_disk.path, expected_bag_bytes=10 * 2**20)
    with pytest.raises(BagError, match=r"MiB free, an episode's bag needs about 10\.0 MiB; free space there"):
        rec.start_episode(episode_id=0, seed=0, stamp_ns=0, policy="expert", noise="none")
    assert "10.0 MiB" in rec.failure and not rec.is_open


def test_a_write_that_hits_a_full_disk_stops_the_episode_with_the_reason(small_disk):
    from acorn.bag import BagReader

    rec = real_recorder(small_disk.path)
    path = rec.start_episode(episode_id=0, seed=0, stamp_ns=0, policy="expert", noise="none")
    noise = np.random.default_rng(0).integers(0, 256, (200, 200, 3), dtype=np.uint8)  # incompressible
    with pytest.raises(BagError, match=r"writing .* failed: .*No space left on device.*not recorded"):
        for step in range(1000):
            rec.record(IMAGE, messages.image(step * 20_000_000, noise))
    assert "No space left on device" in rec.failure and not rec.is_open
    rec.record(JOINTS, joints(20_000_000))  # later messages of the episode are dropped, not raised again
    assert not (path / "metadata.yaml").exists()
    try:
        closed = BagReader(path).closed
    except BagError:  # nothing readable
        closed = False
    assert not closed


def test_the_bag_metadata_holds_sent_and_recorded_counts_and_names_the_lost_topic(tmp_path):
    from acorn.bag import BagReader

    rec = real_recorder(tmp_path)
    rec.start_episode(episode_id=0, seed=0, stamp_ns=0, policy="expert", noise="none")
    pixels = np.zeros((4, 4, 3), dtype=np.uint8)
    for step in range(3):
        rec.record(JOINTS, joints(step * 20_000_000))
    rec.record(IMAGE, messages.image(0, pixels))
    rec.record(IMAGE, messages.image(40_000_000, pixels))
    rec.end_episode({"steps": "2"}, end_stamp_ns=40_000_000, sent={JOINTS: 3, IMAGE: 3})
    path = rec.close()
    metadata = BagReader(path).metadata
    assert (metadata[f"sent:{IMAGE}"], metadata[f"recorded:{IMAGE}"]) == ("3", "2")
    assert message_losses(metadata) == {IMAGE: (2, 3)}
    assert metadata["lost_messages"] == f"{IMAGE} 2/3"


def test_publication_sequence_numbers_count_what_a_publisher_sent_when_the_sim_does_not(tmp_path):
    rec, writers = recorder(tmp_path)
    rec.start_episode(episode_id=0, seed=0, stamp_ns=0, policy="expert", noise="none")
    for step, sequence in enumerate([10, 11, 13]):  # 12 never arrived
        rec.record(JOINTS, cdr(step * 20_000_000), sequence=sequence)
    rec.end_episode({}, end_stamp_ns=40_000_000)
    rec.close()
    assert message_losses(writers[0].metadata) == {JOINTS: (3, 4)}


def test_expected_bag_size_grows_with_frames_and_steps():
    small = expected_bag_bytes(image_size=(96, 128), max_steps=400, image_period=1)
    assert expected_bag_bytes(image_size=(480, 640), max_steps=400, image_period=1) > 5 * small
    assert expected_bag_bytes(image_size=(96, 128), max_steps=400, image_period=50) < small


def test_each_topic_gets_its_publishers_qos_and_the_bag_says_when_it_ran(tmp_path):
    import time

    asked: list[str] = []

    def qos_of(topic: str) -> str | None:
        asked.append(topic)
        return f"- depth: {len(asked)}" if topic == IMAGE else None

    rec, writers = recorder(tmp_path, images="compressed", qos_of=qos_of)
    before = time.time_ns()
    rec.start_episode(episode_id=0, seed=1, stamp_ns=20_000_000, policy="expert", noise="none")
    (writer,) = writers
    assert sorted(asked) == sorted(TOPICS)  # asked per source topic when the bag opens
    compressed = [name for name in writer.qos if name != IMAGE and name.startswith(IMAGE)]
    assert compressed and writer.qos[compressed[0]] is not None  # the camera's QoS on its compressed topic
    assert all(value is None for name, value in writer.qos.items() if name not in compressed)
    assert before <= int(writer.metadata["start_wall_time_ns"]) <= time.time_ns()
    assert time.strptime(writer.metadata["start_wall_time"], "%Y-%m-%dT%H:%M:%SZ")
