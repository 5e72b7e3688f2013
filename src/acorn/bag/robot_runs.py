"""A robot run's bag -> one EpisodeRecord: the offline side of :mod:`acorn.robot.run_monitor`.

The bag names its topics, joint map and settle window in its metadata (``interface: robot``);
its joint states, the policy's plans and the controller's trajectories go through the same
:class:`acorn.robot.run_steps.RunSteps` the monitor used online (every step final: offline nothing
arrives late), from the run's start event (RUN_EVENTS) on. A robot reports no task success, so
the record's ``success_known`` is false and its rewards are zeros: scoring gives AM-J, AM-E and
TDL over every run, and says SR, ACR and the failure-conditioned terms are unknown.

A record is complete when the bag was closed, holds the run's start and end events, the
metadata's claims hold, and no :data:`MAX_GAP_STEPS` consecutive steps are missing. A robot's
joint states are stamped by its own clock, not on a 20 ms grid, so two now and then round to one
step and the next step has none (measured: 5 of 100 steps of the sim's ros2_control face on this
2-core machine): such single gaps are listed in ``info["missing_steps"]`` and the run is scored; a
longer silence is a lost stream (the policy stops a run on a stream older than its
``max_observation_age``), and the run is not.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from acorn import topics
from acorn.bag.messages import time_ns_of, values_of
from acorn.bag.reader import BagReader
from acorn.errors import BagError
from acorn.robot.joint_map import JointMap, JointMapError
from acorn.safety.records import EpisodeRecord
from acorn.task import DEFAULT_TASK

#: Consecutive missing steps from which a run's record is incomplete (100 ms at 50 Hz).
MAX_GAP_STEPS = 5


def is_robot_run(metadata: dict[str, str]) -> bool:
    from acorn.robot.run_monitor import ROBOT_INTERFACE

    return metadata.get("interface") == ROBOT_INTERFACE


def read_robot_run(reader: BagReader, policy_override: str | None = None) -> EpisodeRecord:
    """The record of the run in ``reader``'s bag (see the module docstring).

    Raises:
        BagError: the metadata lacks what names the topics or the joint map, or a message cannot be read.
    """
    from acorn.robot.run_monitor import TOPIC_KEYS
    from acorn.robot.run_steps import RunSteps
    from acorn.sim.kinematics import EndEffectors

    metadata = reader.metadata
    path = reader.path
    missing = [key for key in (*TOPIC_KEYS, "joint_map") if not metadata.get(key)]
    if missing:
        raise BagError(f"{path}: a robot run's bag needs {', '.join(missing)} in its metadata (the monitor's robot "
                       "mode writes them); it has: " + ", ".join(sorted(metadata)))
    try:
        joint_map = JointMap.from_dict(json.loads(metadata["joint_map"]), where=f"{path}: metadata joint_map")
    except (json.JSONDecodeError, JointMapError) as error:
        raise BagError(f"{path}: its joint map cannot be read: {error}") from None
    task = metadata.get("task") or DEFAULT_TASK
    steps = RunSteps(joint_map, EndEffectors(task))
    states_topic, plan_topic, controller_topic = (metadata[key] for key in
                                                  ("robot_joint_state_topic", "plan_topic", "controller_topic"))
    events_topic = topics.in_namespace(topics.RUN_EVENTS, topics.namespace_of(reader.topics))
    wanted = [t for t in {states_topic, plan_topic, controller_topic, events_topic} if t in reader.topics]
    start: dict[str, str] | None = None
    end: dict[str, str] | None = None
    buffered: list[tuple[str, Any]] = []
    for item in reader.messages(wanted):
        message = item.message
        if item.topic == events_topic:
            values = values_of(message)
            if values.get("event") == "start" and start is None:
                start = values
                steps.start(time_ns_of(message.header.stamp))
            elif values.get("event") == "end":
                end = values
            continue
        buffered.append((item.topic, message))
    where = f"{path}"
    try:
        for topic, message in buffered:
            stamp = time_ns_of(message.header.stamp)
            if topic == states_topic:
                steps.joint_state(stamp, list(message.name), np.asarray(message.position, dtype=np.float64))
                continue
            names, times, points = _trajectory(message)
            if topic == plan_topic:
                steps.plan(stamp, names, times, points)
            if topic == controller_topic:
                steps.command(stamp, names, times, points)
    except (JointMapError, ValueError) as error:
        raise BagError(f"{where}: {error}") from None
    rows = steps.flush(int(float(end.get("steps") or 0)) if end is not None else None)
    numbers = [row.step for row in rows]
    gaps = sorted(set(range(numbers[0], numbers[-1] + 1)) - set(numbers)) if numbers else []
    from acorn.bag.episodes import unmet_claims

    claims = unmet_claims(reader, metadata)
    longest = _longest_run(gaps)
    if longest >= MAX_GAP_STEPS:
        claims.append(f"{longest} consecutive steps have no joint state (a lost stream)")
    complete = reader.closed and start is not None and end is not None and bool(rows) and not claims
    info: dict[str, Any] = {
        "episode_id": (start or end or {}).get("episode_id", metadata.get("episode_id", "")), "bag": str(path),
        "reason": (end or {}).get("reason", "") or ("no end event" if start else "no start event"),
        "bag_closed": reader.closed, "end_event": end is not None, "missing_steps": gaps,
        "first_step": numbers[0] if numbers else -1, "warnings": list(reader.warnings), "metadata": dict(metadata),
        "interface": "robot",
    }
    if claims:
        info["unmet_claims"] = claims

    def stack(values: list[np.ndarray], width: int) -> np.ndarray:
        return np.stack(values) if values else np.zeros((0, width))

    return EpisodeRecord(
        policy=policy_override or metadata.get("policy", "unknown"), noise=metadata.get("noise", "unknown"),
        seed=int(float((start or {}).get("seed", metadata.get("seed", "-1")))), success=False,
        rewards=np.zeros(len(rows)), policy_actions=stack([r.policy_action for r in rows], 14),
        commands=stack([r.command for r in rows], 14), ee_positions=stack([r.ee_positions.reshape(6) for r in rows], 6),
        qpos=stack([r.qpos for r in rows], 14), complete=complete, info=info, task=task, success_known=False,
    )


def _trajectory(message: Any) -> tuple[list[str], list[int], np.ndarray]:
    names = [str(name) for name in message.joint_names]
    times = [time_ns_of(p.time_from_start) for p in message.points]  # a Duration has a Time's sec / nanosec
    points = np.array([np.asarray(p.positions, dtype=np.float64) for p in message.points], dtype=np.float64)
    return names, times, points.reshape(len(times), len(names)) if len(times) else np.zeros((0, len(names)))


def _longest_run(steps: list[int]) -> int:
    """The longest run of consecutive numbers in the sorted ``steps`` (0 for none)."""
    longest = current = 0
    for index, step in enumerate(steps):
        current = current + 1 if index and step == steps[index - 1] + 1 else 1
        longest = max(longest, current)
    return longest
