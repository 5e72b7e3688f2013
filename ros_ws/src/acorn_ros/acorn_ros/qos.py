"""Quality-of-service profiles of the stack's topics, named once (publishers and subscribers agree).

- Camera images: sensor-data QoS (best effort, keep last 5). A lost frame is not retransmitted;
  in lockstep the sim bridge re-sends the current observation while it waits, so a loss costs
  one re-send period, never a deadlock.
- Per-step state (joint states, end-effector poses, sim step, commands, actions, noise events):
  reliable, keep last ``STATE_DEPTH``. Reliable keep-last still drops the oldest sample once a
  reader lags by more than the depth, and the lockstep loop does not wait for the recorder:
  with depth 50 a sweep at ~100 steps/s lost up to 42 steps of a bag when the safety monitor
  fell behind (start-up, two stacks on two cores). 1000 steps (more than two 400-step episodes)
  costs little memory (≤ ~6 MB for the largest per-step message, a 50-row chunk).
- The recorder's camera subscription: best effort like every camera reader, but keep last
  ``RECORDER_IMAGE_DEPTH``. Two stacks side by side (two ``acorn run --policy expert --episodes 1``
  at 480x640, 2 cores busy) lost 13 of 220 frames in one bag (207/220; 217/217 in the other) while
  every reliable topic arrived whole: the monitor, writing zstd chunks, fell more than 5 frames
  (the sensor-data depth) behind and its reader history overwrote them. 50 frames (~46 MB at
  480x640) is 1 s of camera at 50 Hz.
- Episode events: reliable + transient local, keep last 1, so a late joiner gets the last event.
- ``/clock``: reliable, keep last 1 (compatible with rclpy's best-effort TimeSource subscription).
- The live safety topic: reliable + transient local, keep last 1, so a viewer that joins late
  (or whose match completes after the writer's) gets the current state at once.
- The recorder's status: reliable + transient local, keep last 10 ("ready", then failures).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

from acorn import topics
from acorn.bag.metadata import duration_entry, qos_profiles_yaml

STATE_DEPTH = 1000

IMAGE_QOS: QoSProfile = qos_profile_sensor_data
RECORDER_IMAGE_DEPTH = 50
RECORDER_IMAGE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=RECORDER_IMAGE_DEPTH, reliability=ReliabilityPolicy.BEST_EFFORT
)
STATE_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=STATE_DEPTH, reliability=ReliabilityPolicy.RELIABLE
)
EVENT_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
SAFETY_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
#: The recorder's status: a late joiner (the launcher) still gets "ready" and the recent failures.
RECORDER_STATUS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
#: A progress signal: only the newest message matters (the launcher's view of the sim's steps).
PROGRESS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE)
#: /diagnostics: rclpy's default (reliable, volatile, keep last 10), as diagnostic tools use it.
DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: Subscribers of episode events keep more than one, so a start right after an end is not lost
#: between two callbacks; a late joiner still gets only the publisher's last event.
EVENT_SUBSCRIBER_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


#: The publishers' QoS of the topics whose QoS is not STATE_QOS (every other stack topic).
_PUBLISHED_QOS: dict[str, QoSProfile] = {
    topics.CAMERA_IMAGE: IMAGE_QOS,
    topics.EPISODE_EVENTS: EVENT_QOS,
    topics.CLOCK: CLOCK_QOS,
    topics.SAFETY: SAFETY_QOS,
    topics.DIAGNOSTICS: DIAGNOSTICS_QOS,
    topics.RECORDER_STATUS: RECORDER_STATUS_QOS,
}


def published_qos(topic: str) -> QoSProfile:
    """The QoS the stack's publisher of ``topic`` offers."""
    return _PUBLISHED_QOS.get(topic, STATE_QOS)


def _entry(qos: QoSProfile, history: QoSProfile) -> dict[str, Any]:
    return {
        "history": history.history.name.lower(),
        "depth": int(history.depth),
        "reliability": qos.reliability.name.lower(),
        "durability": qos.durability.name.lower(),
        "deadline": duration_entry(qos.deadline.nanoseconds),
        "lifespan": duration_entry(qos.lifespan.nanoseconds),
        "liveliness": qos.liveliness.name.lower(),
        "liveliness_lease_duration": duration_entry(qos.liveliness_lease_duration.nanoseconds),
        "avoid_ros_namespace_conventions": bool(qos.avoid_ros_namespace_conventions),
    }


def offered_qos_yaml(topic: str, discovered: Sequence[QoSProfile]) -> str:
    """``offered_qos_profiles`` of ``topic`` as rosbag2 records it: one profile per publisher.

    Reliability, durability, deadline, lifespan and liveliness are the discovered publishers'
    own. DDS discovery does not carry history or depth (rmw reports them as unknown, 0), so where
    a discovered profile agrees with the stack's publisher QoS of the topic in reliability and
    durability, the history and depth are that one's; otherwise they stay as discovered. With no
    publisher discovered, the stack's own profile is recorded.
    """
    ours = published_qos(topic)
    if not discovered:
        return qos_profiles_yaml([_entry(ours, ours)])
    entries = []
    for qos in discovered:
        same = (qos.reliability, qos.durability) == (ours.reliability, ours.durability)
        entries.append(_entry(qos, ours if same and qos.history == HistoryPolicy.UNKNOWN else qos))
    return qos_profiles_yaml(entries)
