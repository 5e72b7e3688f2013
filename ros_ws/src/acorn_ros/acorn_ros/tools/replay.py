"""Publishing a bag onto live ROS 2 topics with its original timing (``acorn replay``).

Messages go out as the recorded CDR bytes (rclpy's ``Publisher.publish`` accepts ``bytes``), so a
replayed message equals the recorded one byte for byte; the message class is only needed for the
topic type. The timing (and the generated ``/clock``) is :func:`acorn.bag.replay.timeline`.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from acorn import exit_codes
from acorn import topics as topic_names
from acorn.bag.metadata import parse_qos_yaml
from acorn.bag.reader import BagReader
from acorn.bag.replay import CLOCK_TYPE, ReplayStats, timeline
from acorn.errors import BagError

MIN_HISTORY_DEPTH = 100  # replay bursts (rate > 1) must not overwrite unsent samples


def message_class(msgtype: str) -> type:
    """The rclpy message class of ``pkg/msg/Name`` (or ``pkg/srv/Name_Event``).

    Raises:
        BagError: the package's Python messages are not installed.
    """
    package, _, name = msgtype.rpartition("/")
    try:
        module = importlib.import_module(package.replace("/", "."))
        return getattr(module, name)  # type: ignore[no-any-return]
    except (ImportError, AttributeError):
        raise BagError(
            f"no Python message type {msgtype}: install the ROS package "
            f"{msgtype.split('/')[0]} (its messages) to replay this topic"
        ) from None


def qos_profile(qos_yaml: str) -> Any:
    """An rclpy QoSProfile from a recorded ``offered_qos_profiles`` (first profile).

    Reliability and durability are kept; history is keep-last with depth >= 100.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    profiles = parse_qos_yaml(qos_yaml, what="recorded QoS") if qos_yaml else []
    first = profiles[0] if profiles else {}
    reliability = str(first.get("reliability", "reliable")).lower()
    durability = str(first.get("durability", "volatile")).lower()
    depth = first.get("depth", 10)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=max(int(depth) if isinstance(depth, int) else 10, MIN_HISTORY_DEPTH),
        reliability=(
            ReliabilityPolicy.BEST_EFFORT if reliability in ("best_effort", "2") else ReliabilityPolicy.RELIABLE
        ),
        durability=(
            DurabilityPolicy.TRANSIENT_LOCAL if durability in ("transient_local", "1") else DurabilityPolicy.VOLATILE
        ),
    )


class BagReplayer:
    """Publishes a bag's messages on a node (one publisher per replayed topic).

    Args:
        node: an rclpy node.
        reader: the bag.
        topics: topics to replay (all when None); ``/clock`` is added when ``clock``.
        clock: publish ``/clock`` (recorded, or generated from log times).
    """

    def __init__(
        self, node: Any, reader: BagReader, *, topics: Iterable[str] | None = None, clock: bool = True
    ) -> None:
        self.node = node
        self.reader = reader
        wanted = list(reader.topics) if topics is None else list(topics)
        unknown = [t for t in wanted if t not in reader.topics]
        if unknown:
            raise BagError(
                f"{reader.path}: no topic {', '.join(unknown)}; topics: {', '.join(sorted(reader.topics))}"
            )
        self.has_clock = topic_names.ROS_CLOCK in reader.topics
        if clock and self.has_clock and topic_names.ROS_CLOCK not in wanted:
            wanted.append(topic_names.ROS_CLOCK)
        if not clock:
            wanted = [t for t in wanted if t != topic_names.ROS_CLOCK]
        self.synthetic_clock = clock and not self.has_clock
        self.skipped: dict[str, str] = {}
        self.publishers: dict[str, Any] = {}
        for name in wanted:
            info = reader.topics[name]
            try:
                cls = message_class(info.msgtype)
            except BagError as error:
                self.skipped[name] = str(error)
                continue
            self.publishers[name] = node.create_publisher(cls, name, qos_profile(info.qos_yaml))
        if self.synthetic_clock:
            self.publishers[topic_names.ROS_CLOCK] = node.create_publisher(
                message_class(CLOCK_TYPE), topic_names.ROS_CLOCK, qos_profile("")
            )
        if not any(name in reader.topics for name in self.publishers):  # a generated /clock alone is nothing
            raise BagError(
                f"{reader.path}: nothing to replay ({'; '.join(self.skipped.values()) or 'no topics'}); "
                "install the message packages the bag uses, or pick other --topics"
            )

    def wait_for_subscribers(self, count: int, timeout_s: float) -> bool:
        """Wait until every publisher has ``count`` subscribers; False after ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if all(p.get_subscription_count() >= count for p in self.publishers.values()):
                return True
            time.sleep(0.02)
        return False

    def wait_until_delivered(self, timeout_s: float) -> bool:
        """Wait until every reliable subscriber acknowledged what was published; False on timeout.

        Without it a replay that exits right after its last message can take samples still being
        retransmitted (a subscriber matched late) down with the process.
        """
        from rclpy.duration import Duration

        deadline = time.monotonic() + timeout_s
        for publisher in self.publishers.values():
            left = max(0.0, deadline - time.monotonic())
            if not publisher.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                return False
        return True

    def play(self, *, rate: float = 1.0, should_continue: Callable[[], bool] = lambda: True) -> ReplayStats:
        """Publish one pass of the bag at ``rate`` x its original speed."""
        stats = ReplayStats(skipped_topics=dict(self.skipped))
        topics = [t for t in self.publishers if t in self.reader.topics]
        start = time.monotonic()
        first = last = None
        stream = timeline(self.reader.messages(topics, raw=True), rate=rate, synthetic_clock=self.synthetic_clock)
        for message in stream:
            if not should_continue():
                break
            self.publishers[message.topic].publish(message.message)
            stats.messages += 1
            stats.per_topic[message.topic] = stats.per_topic.get(message.topic, 0) + 1
            first = message.log_time_ns if first is None else first
            last = message.log_time_ns
        stats.wall_s = time.monotonic() - start
        stats.bag_duration_s = ((last or 0) - (first or 0)) / 1e9
        return stats


def replay(args: argparse.Namespace, bag: Path) -> int:
    """``acorn replay`` once its arguments are checked (:mod:`acorn_ros.commands.replay`): play ``bag``."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    reader = BagReader(bag)
    for warning in reader.warnings:
        print(f"acorn replay: warning: {warning}", file=sys.stderr)
    rclpy.init()
    node = rclpy.create_node("acorn_replay")
    try:
        replayer = BagReplayer(node, reader, topics=args.topics, clock=not args.no_clock)
        for topic, why in replayer.skipped.items():
            print(f"acorn replay: skipping {topic}: {why}", file=sys.stderr)
        if args.wait_for_subscribers and not replayer.wait_for_subscribers(
            args.wait_for_subscribers, args.wait_timeout
        ):
            print(f"acorn replay: warning: not every topic has {args.wait_for_subscribers} subscriber(s) "
                  f"after {args.wait_timeout} s; playing anyway", file=sys.stderr)
        time.sleep(args.delay)
        passes = 0
        while True:
            stats = replayer.play(rate=args.rate, should_continue=rclpy.ok)
            passes += 1
            print(f"acorn replay: pass {passes}: {stats.messages} messages on {len(stats.per_topic)} topics, "
                  f"{stats.bag_duration_s:.2f} s of bag time in {stats.wall_s:.2f} s (rate {args.rate})",
                  flush=True)
            if stats.messages == 0 and rclpy.ok():
                print(f"acorn replay: error: published nothing: the replayed topics of {args.bag} hold no "
                      "message; pick other --topics", file=sys.stderr)
                return exit_codes.INVALID
            if not args.loop or not rclpy.ok():
                break
        if rclpy.ok() and not replayer.wait_until_delivered(args.wait_timeout):
            print(f"acorn replay: warning: not every subscriber acknowledged the last messages within "
                  f"{args.wait_timeout} s", file=sys.stderr)
    except (KeyboardInterrupt, ExternalShutdownException):
        print("acorn replay: interrupted", file=sys.stderr)
        return exit_codes.INTERRUPTED
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0
