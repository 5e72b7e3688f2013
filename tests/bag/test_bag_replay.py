"""``acorn replay``: timing (without DDS) and a byte-exact round trip through real ROS 2 topics."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from acorn import topics
from acorn.bag import BagReader
from acorn.bag.messages import deserialize, time_ns_of
from acorn.bag.reader import BagMessage
from acorn.bag.replay import timeline
from acorn.bag.synthetic import make_episode, write_episode_bag
from acorn.errors import BagError, ConfigError
from acorn_ros.tools.replay import message_class


class FakeTime:
    """A clock that only moves when slept on."""

    def __init__(self) -> None:
        self.now = 100.0
        self.sleeps: list[float] = []

    def monotonic(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.sleeps.append(seconds)
        self.now += seconds


def _messages(times_ns: list[int]) -> list[BagMessage]:
    return [BagMessage("/x", "std_msgs/msg/String", t, b"") for t in times_ns]


def test_timeline_publishes_each_message_at_its_bag_time_divided_by_rate() -> None:
    clock = FakeTime()
    published = []
    for message in timeline(_messages([5_000_000_000, 5_020_000_000, 5_100_000_000]), rate=2.0,
                            now=clock.monotonic, sleep=clock.sleep):
        published.append((round(clock.now - 100.0, 9), message.log_time_ns))
    assert published == [(0.0, 5_000_000_000), (0.01, 5_020_000_000), (0.05, 5_100_000_000)]


def test_timeline_generates_clock_messages_for_a_bag_without_clock() -> None:
    clock = FakeTime()
    out = list(timeline(_messages([0, 4_000_000, 12_000_000]), rate=1.0, now=clock.monotonic,
                        sleep=clock.sleep, synthetic_clock=True))
    clocks = [deserialize(m.message, "rosgraph_msgs/msg/Clock") for m in out if m.topic == topics.ROS_CLOCK]
    assert [time_ns_of(c.clock) for c in clocks] == [0, 12_000_000]  # at most one per 10 ms
    assert [m.topic for m in out].count("/x") == 3


def test_timeline_refuses_a_rate_that_is_not_positive() -> None:
    with pytest.raises(ConfigError, match="rate must be > 0"):
        list(timeline(_messages([0]), rate=0.0))


def test_message_class_of_an_uninstalled_package_names_the_package() -> None:
    with pytest.raises(BagError, match="install the ROS package test_msgs"):
        message_class("test_msgs/msg/BasicTypes")


@pytest.fixture
def replay_domain() -> Iterator[int]:
    from acorn_ros.launcher.domain import lease_domain

    lease = lease_domain()
    try:
        yield lease.domain_id
    finally:
        lease.release()


@pytest.mark.ros
def test_replayed_messages_equal_the_recorded_ones_up_to_cdr_padding(tmp_path: Path, replay_domain: int) -> None:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from acorn.environment import apply_defaults

    bag = write_episode_bag(tmp_path / "bag", make_episode(steps=25, seed=4, success=True), metadata={})
    reader = BagReader(bag)
    # the stack's own clock is a recorded topic like the others; /clock is generated for use_sim_time
    replayed = [topics.JOINT_STATES, topics.COMMAND, topics.SIM_STEP, topics.POLICY_CHUNK, topics.CLOCK]
    expected: dict[str, list[bytes]] = {name: [] for name in replayed}
    for message in reader.messages(list(expected), raw=True):
        expected[message.topic].append(message.message)

    env = dict(os.environ, ROS_DOMAIN_ID=str(replay_domain))
    apply_defaults(env)
    context = Context()
    rclpy.init(context=context, domain_id=replay_domain)
    node = rclpy.create_node("replay_probe", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    received: dict[str, list[bytes]] = {name: [] for name in expected}
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    for name in expected:
        cls = message_class(reader.topics[name].msgtype)
        node.create_subscription(cls, name, lambda data, n=name: received[n].append(bytes(data)), qos, raw=True)
    generated: list[bytes] = []
    node.create_subscription(message_class("rosgraph_msgs/msg/Clock"), topics.ROS_CLOCK,
                             lambda data: generated.append(bytes(data)), qos, raw=True)
    command = [sys.executable, "-m", "acorn.cli", "replay", str(bag), "--rate", "2", "--topics", *replayed,
               "--wait-for-subscribers", "1", "--delay", "0.2"]
    process = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline and any(len(received[n]) < len(expected[n]) for n in expected):
            executor.spin_once(timeout_sec=0.05)
        output, _ = process.communicate(timeout=30.0)
    finally:
        if process.poll() is None:
            process.kill()
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
    assert process.returncode == 0, output
    match = re.search(r"pass 1: \d+ messages on \d+ topics, ([\d.]+) s of bag time in ([\d.]+) s", output)
    assert match, output
    bag_s, wall_s = float(match.group(1)), float(match.group(2))
    assert bag_s == pytest.approx(0.5) and wall_s >= 0.9 * bag_s / 2  # original timing at rate 2
    for name in expected:
        assert len(received[name]) == len(expected[name]), f"{name}: {len(received[name])} of {len(expected[name])}"
        for got, sent in zip(received[name], expected[name], strict=True):
            assert _same_cdr(got, sent), name
    assert generated, f"no {topics.ROS_CLOCK} generated for a bag without one"


def _same_cdr(received: bytes, recorded: bytes) -> bool:
    """Equal bytes, except that the middleware pads a sample with zeros to a multiple of 4 bytes."""
    padding = received[len(recorded):]
    return received[: len(recorded)] == recorded and len(padding) < 4 and not any(padding)


@pytest.mark.ros
def test_replay_of_a_bag_whose_types_are_not_installed_fails_naming_them(replay_domain: int) -> None:
    from bag_support import REALBAGS

    bag = REALBAGS / "rosbag2" / "cdr_test"  # test_msgs/* only: not installed here
    if not bag.is_dir():
        pytest.skip(f"real-bag fixtures not found at {REALBAGS}")
    env = dict(os.environ, ROS_DOMAIN_ID=str(replay_domain))
    done = subprocess.run([sys.executable, "-m", "acorn.cli", "replay", str(bag), "--delay", "0"], env=env,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2, done.stdout + done.stderr
    assert "nothing to replay (no Python message type test_msgs/msg/" in done.stderr
    assert "install the message packages the bag uses" in done.stderr
    assert "0 messages" not in done.stdout


@pytest.mark.ros
def test_replay_that_published_nothing_exits_1(replay_domain: int) -> None:
    from bag_support import REALBAGS

    bag = REALBAGS / "rosbag2" / "only_topics.mcap"  # /rosout has 0 messages
    if not bag.is_file():
        pytest.skip(f"real-bag fixtures not found at {REALBAGS}")
    env = dict(os.environ, ROS_DOMAIN_ID=str(replay_domain))
    done = subprocess.run([sys.executable, "-m", "acorn.cli", "replay", str(bag), "--topics", "/rosout", "--no-clock",
                           "--delay", "0"], env=env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 1, done.stdout + done.stderr
    assert "acorn replay: error: published nothing" in done.stderr
