"""Replaying a bag onto live ROS 2 topics with its original timing (``acorn replay``).

Messages go out as the recorded CDR bytes (rclpy's ``Publisher.publish`` accepts ``bytes`` and
hands them to ``rmw_publish_serialized_message``), so a replayed message equals the recorded one
byte for byte; the publisher's message class is only needed for the topic type
(``pkg/msg/Name`` -> ``pkg.msg.Name``). Timing: message ``i`` is published at wall time
``start + (t_i - t_0) / rate``. ``/clock`` is replayed as recorded; a bag without it (the
stack's bags hold their own stack's clock, ``/acorn/clock``, replayed like any topic) gets a
``rosgraph_msgs/Clock`` from the log times (at most one per 10 ms of bag time), as
``ros2 bag play --clock`` would give, for tools that run on ``use_sim_time``.

This module is the ROS-free half: :func:`timeline` (the scheduling) is plain Python and tested
without DDS; the publishers are the ROS package's bag replayer (``acorn replay``).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field

from acorn import topics as topic_names
from acorn.bag.messages import clock as clock_cdr
from acorn.bag.reader import BagMessage
from acorn.errors import ConfigError

CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
SYNTHETIC_CLOCK_PERIOD_NS = 10_000_000  # a generated /clock at most every 10 ms of bag time


@dataclass
class ReplayStats:
    """What one replay pass published."""

    messages: int = 0
    per_topic: dict[str, int] = field(default_factory=dict)
    bag_duration_s: float = 0.0
    wall_s: float = 0.0
    skipped_topics: dict[str, str] = field(default_factory=dict)  # topic -> why


def timeline(
    messages: Iterable[BagMessage],
    *,
    rate: float,
    now: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
    synthetic_clock: bool = False,
) -> Iterator[BagMessage]:
    """Yield ``messages`` each at its time: ``start + (t - t_0) / rate`` [s of ``now()``].

    With ``synthetic_clock`` a ``/clock`` message (raw CDR) is yielded before a message whose log
    time is at least 10 ms past the last generated clock.
    """
    if not rate > 0:
        raise ConfigError(f"replay rate must be > 0, got {rate}")
    start = now()
    first: int | None = None
    last_clock: int | None = None
    for message in messages:
        if first is None:
            first = message.log_time_ns
        due = start + (message.log_time_ns - first) / 1e9 / rate
        delay = due - now()
        if delay > 0:
            sleep(delay)
        if synthetic_clock and (
            last_clock is None or message.log_time_ns - last_clock >= SYNTHETIC_CLOCK_PERIOD_NS
        ):
            last_clock = message.log_time_ns
            yield BagMessage(topic_names.ROS_CLOCK, CLOCK_TYPE, message.log_time_ns, clock_cdr(message.log_time_ns))
        yield message
