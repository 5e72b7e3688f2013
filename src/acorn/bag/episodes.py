# Over 400 lines: a bag -> EpisodeRecord in one place (the one table of recorded topics, the whole-episode
# rule the sweep, the launcher and the scorer share); its parts are one read pass.
"""Episode records for scoring, read from bags (ours, or any rosbag2 bag with our topics).

What is read, per topic of :mod:`acorn.topics` (every message of one control step carries the
step's sim-time stamp ``t_k`` in its header):

==================  =========================================================================
SIM_STEP            defines the episode's steps: ``episode_id``, ``step``, ``reward`` (of the
                    transition *into* the state at ``t_k``; 0 at reset), ``success``, ``done``
JOINT_STATES        ``qpos[k]`` at ``t_k``, reordered by joint name to ``JOINT_NAMES``
EE_POSES            ``ee_positions[k]`` = [left xyz, right xyz] at ``t_k`` [m]
POLICY_ACTION       ``policy_actions[k]``, stamped ``t_k`` (the observation it answers)
COMMAND             ``commands[k]``, the executed (noised) command, stamped ``t_k``
EPISODE_EVENTS      ``start`` (seed) and ``end`` (success, steps, reason); optional
NOISE_EVENT         ``preset``; optional (fallback for the noise label)
==================  =========================================================================

Control step ``k`` is a SIM_STEP stamp that has a command; ``rewards[k]`` is the reward carried by
the *next* SIM_STEP (the result of command ``k``), as gym-aloha's rollouts collect it. The last
observation (after the last command) has no command and adds no row.

Labels come from the bag's custom metadata (keys ``policy``, ``noise``, ``seed``) when present,
else from the messages (EPISODE_EVENTS seed, NOISE_EVENT preset), so bags recorded by plain
``ros2 bag record`` score too. An episode is ``complete`` only when its bag was closed, its end
event is present and every step has all five values. A bag with no step at all still gives one
(empty, incomplete) record, so an episode attempt is counted, never silently dropped.

Metadata keys read: ``policy``, ``noise`` (or ``noise_preset``), ``seed``, ``episode_id``,
``end_success``, ``end_reason`` (what :mod:`acorn.deploy.recording` adds at the episode's end).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import numpy as np

from acorn import interfaces, payloads, topics
from acorn.bag.messages import time_ns_of, values_of
from acorn.bag.reader import BagReader
from acorn.bag.robot_runs import is_robot_run, read_robot_run
from acorn.errors import AcornError, BagError, CdrError
from acorn.safety.records import EpisodeRecord
from acorn.task import DEFAULT_TASK

#: Every topic the monitor records, with its message type.
RECORDED_TOPICS: Final[dict[str, str]] = {
    topics.CLOCK: "rosgraph_msgs/msg/Clock",
    topics.CAMERA_IMAGE: "sensor_msgs/msg/Image",
    topics.JOINT_STATES: "sensor_msgs/msg/JointState",
    topics.EE_POSES: "geometry_msgs/msg/PoseArray",
    topics.SIM_STEP: interfaces.SIM_STEP,
    topics.EPISODE_EVENTS: interfaces.EPISODE_EVENT,
    topics.COMMAND: "sensor_msgs/msg/JointState",
    topics.POLICY_ACTION: "sensor_msgs/msg/JointState",
    topics.POLICY_CHUNK: "trajectory_msgs/msg/JointTrajectory",
    topics.POLICY_STATUS: interfaces.POLICY_STATUS,
    topics.NOISE_EVENT: interfaces.NOISE_EVENT,
    topics.SAFETY: interfaces.SAFETY_TERMS,  # diagnostic_msgs/msg/DiagnosticArray in bags before acorn_interfaces
    topics.HALT: "std_msgs/msg/String",
    topics.POLICY_TRAJECTORY: "trajectory_msgs/msg/JointTrajectory",
    topics.COMMAND_TRAJECTORY: "trajectory_msgs/msg/JointTrajectory",
    topics.CHUNK_SWITCH: interfaces.CHUNK_SWITCH,
}

#: Topics without which no episode can be scored.
REQUIRED_TOPICS: Final[tuple[str, ...]] = (
    topics.SIM_STEP,
    topics.JOINT_STATES,
    topics.EE_POSES,
    topics.POLICY_ACTION,
    topics.COMMAND,
)
OPTIONAL_TOPICS: Final[tuple[str, ...]] = (topics.EPISODE_EVENTS, topics.NOISE_EVENT)


def parse_bool(text: str) -> bool:
    """A payload boolean (:func:`acorn.payloads.parse_bool`); an empty value (a plain-ROS bag) is false."""
    if not text.strip():
        return False
    try:
        return payloads.parse_bool(text)
    except ValueError:
        raise BagError(f"expected a boolean, got {text!r}") from None


@dataclass
class _Episode:
    """The raw per-stamp values of one episode while a bag is read."""

    episode_id: str
    sim_steps: dict[int, dict[str, str]] = field(default_factory=dict)
    start: dict[str, str] | None = None
    end: dict[str, str] | None = None


def _known(label: str | None) -> str | None:
    """A metadata label, or None where the recorder did not know it ("" / "unknown")."""
    return None if label is None or label.strip() in ("", "unknown") else label


def _joint_order(names: Sequence[str], joint_names: Sequence[str], where: str) -> np.ndarray | None:
    """Index array putting a JointState's values into ``joint_names`` order (None: keep)."""
    if not names or list(names) == list(joint_names):
        return None
    if sorted(names) != sorted(joint_names):
        raise BagError(
            f"{where}: joint names {list(names)} are not the 14 joints {list(joint_names)}"
        )
    position = {name: i for i, name in enumerate(names)}
    return np.array([position[name] for name in joint_names], dtype=np.int64)


def _vector(names: Sequence[str], position: np.ndarray, joint_names: Sequence[str], where: str) -> np.ndarray:
    values = np.asarray(position, dtype=np.float64)  # (14,)
    if values.shape != (len(joint_names),):
        raise BagError(f"{where}: expected {len(joint_names)} positions, got {values.shape[0]}")
    order = _joint_order(list(names), joint_names, where)
    return values if order is None else values[order]


def _ee(positions: np.ndarray, where: str) -> np.ndarray:
    if len(positions) != 2:
        raise BagError(f"{where}: expected 2 poses [left, right], got {len(positions)}")
    return np.asarray(positions, dtype=np.float64).reshape(6)


def _read_vector(reader: BagReader, item: Any, topic: str, joint_names: Sequence[str], path: Path) -> tuple[int, np.ndarray]:
    """The stamp and vector of a JointState (positions in ``joint_names`` order) or PoseArray
    (the two xyz, ``(6,)``) message: read from its CDR by :mod:`acorn.cdr` (the bags' own type),
    else decoded through the bag's schema."""
    from acorn.cdr import joint_state_codec, read_pose_positions

    poses = topic == topics.EE_POSES
    if item.msgtype == RECORDED_TOPICS[topic]:
        try:
            if poses:
                stamp, positions = read_pose_positions(item.message)
            else:
                state = joint_state_codec(tuple(joint_names)).decode(item.message)
                stamp, names, positions = state.stamp_ns, state.names, state.position
        except CdrError as error:
            raise BagError(f"{path}: message on {item.topic} at {item.log_time_ns} ns does not decode as "
                           f"{item.msgtype}: {error}") from None
    else:
        message = reader.decode(item, path).message
        stamp = time_ns_of(message.header.stamp)
        if poses:
            positions = np.array([[p.position.x, p.position.y, p.position.z] for p in message.poses]).reshape(-1, 3)
        else:
            names, positions = tuple(message.name), np.asarray(message.position, dtype=np.float64)
    where = f"{path}: {item.topic} at {stamp} ns"
    return stamp, (_ee(positions, where) if poses else _vector(names, positions, joint_names, where))


def read_episode_records(
    paths: Path | str | Iterable[Path | str], *, policy: str | None = None
) -> list[EpisodeRecord]:
    """Read every episode of the given bags.

    Args:
        paths: one bag or several: directories or ``.mcap`` files (one episode per bag; a bag holding
            several episodes, told apart by SIM_STEP's ``episode_id``, gives several records).
        policy: policy label overriding the bag's metadata (for bags recorded without it).

    Raises:
        BagError: a bag cannot be read, lacks a required topic, or holds malformed values.
    """
    if isinstance(paths, (str, Path)):
        paths = [paths]
    records: list[EpisodeRecord] = []
    for path in paths:
        records.extend(_read_bag(Path(path), policy))
    return records


#: The topics whose vectors fill an EpisodeRecord's arrays (JointState positions, PoseArray xyz).
VECTOR_TOPICS: Final[tuple[str, ...]] = (topics.JOINT_STATES, topics.EE_POSES, topics.POLICY_ACTION, topics.COMMAND)


def check_whole_episode(path: Path | str, seed: int) -> tuple[int, dict[str, str], str]:
    """Whether the bag at ``path`` is one whole episode of ``seed``, as :func:`why_unfinished`
    judges its records, without decoding the joint and pose vectors (only their stamps).

    Returns:
        (steps the bag holds, its metadata, why it is not one whole episode or ""). The vectors'
        values are the scorer's to read (:func:`read_episode_records`: about 1 270 messages of a
        210-step bag of ours, the 840 joint and pose vectors read from their CDR by
        :mod:`acorn.cdr`); here about 210 are decoded (the sim steps and the two episode events;
        the launcher checks every episode's bag).

    Raises:
        BagError: the bag cannot be read or lacks a required topic.
    """
    records = _read_bag(Path(path), None, decode_vectors=False)
    metadata = records[0].info["metadata"] if records else {}
    return sum(record.length for record in records), metadata, why_unfinished(records, seed)


def _read_bag(path: Path, policy_override: str | None, *, decode_vectors: bool = True) -> list[EpisodeRecord]:
    """The records of one bag; ``decode_vectors`` False: the VECTOR_TOPICS' stamps only, their
    values zeros, and no NOISE_EVENT (a label, no part of the verdict): for
    :func:`check_whole_episode`, never for scoring."""
    from acorn.sim.constants import JOINT_NAMES  # imported here: it loads gym-aloha's assets path

    reader = BagReader(path)
    if is_robot_run(reader.metadata):
        return [read_robot_run(reader, policy_override)]
    # A stack run in another namespace recorded its topics there: read them by their stack names.
    namespace = topics.namespace_of(reader.topics)
    canonical = {topics.in_namespace(name, namespace): name for name in RECORDED_TOPICS}
    present = {canonical.get(name, name) for name in reader.topics}
    missing = [topics.in_namespace(name, namespace) for name in REQUIRED_TOPICS if name not in present]
    if missing:
        raise BagError(
            f"{path} lacks the topics scoring needs: {', '.join(missing)} (it has: "
            f"{', '.join(sorted(reader.topics)) or 'none'})"
        )
    optional = tuple(t for t in OPTIONAL_TOPICS if t in present and (decode_vectors or t != topics.NOISE_EVENT))
    wanted = [topics.in_namespace(t, namespace) for t in REQUIRED_TOPICS + optional]
    episodes: dict[str, _Episode] = {}
    owner: dict[int, str] = {}  # stamp -> episode id (from SIM_STEP)
    per_stamp: dict[str, dict[int, np.ndarray]] = {name: {} for name in VECTOR_TOPICS}
    presets: list[str] = []
    unassigned_events: list[tuple[int, dict[str, str]]] = []
    from acorn.deploy.recording import cdr_stamp_ns

    placeholders = {name: np.zeros(6 if name == topics.EE_POSES else len(JOINT_NAMES)) for name in VECTOR_TOPICS}
    for item in reader.messages(wanted, raw=True):
        topic = canonical[item.topic]
        if topic in VECTOR_TOPICS:  # read from the bytes, or (checking) only their stamp
            if decode_vectors:
                stamp, vector = _read_vector(reader, item, topic, JOINT_NAMES, path)
                per_stamp[topic][stamp] = vector
            else:
                per_stamp[topic][cdr_stamp_ns(item.message)] = placeholders[topic]
            continue
        item = reader.decode(item)
        wire_topic, log_time_ns, message = item.topic, item.log_time_ns, item.message
        stamp = time_ns_of(message.header.stamp) if hasattr(message, "header") else log_time_ns
        where = f"{path}: {wire_topic} at {stamp} ns"
        if topic == topics.SIM_STEP:
            values = values_of(message)
            episode_id = values.get("episode_id", "")
            episode = episodes.setdefault(episode_id, _Episode(episode_id))
            if stamp in owner and owner[stamp] != episode_id:
                raise BagError(
                    f"{where}: sim-time stamp used by episodes {owner[stamp]} and {episode_id}; "
                    "the sim clock restarted inside one bag: record one bag per episode"
                )
            owner[stamp] = episode_id
            episode.sim_steps[stamp] = values
        elif topic == topics.EPISODE_EVENTS:
            unassigned_events.append((stamp, values_of(message)))
        elif topic == topics.NOISE_EVENT:
            preset = values_of(message).get("preset")
            if preset:
                presets.append(preset)
    for stamp, values in unassigned_events:
        episode_id = values.get("episode_id", owner.get(stamp, ""))
        episode = episodes.setdefault(episode_id, _Episode(episode_id))
        if values.get("event") == "start":
            episode.start = values
        elif values.get("event") == "end":
            episode.end = values

    metadata = reader.metadata
    if not episodes:  # an episode attempt that recorded no step (e.g. killed at once)
        episodes[metadata.get("episode_id", "")] = _Episode(metadata.get("episode_id", ""))
    single = len(episodes) == 1
    records = []
    for episode in sorted(episodes.values(), key=lambda e: min(e.sim_steps, default=0)):
        records.append(
            _record(episode, per_stamp, reader, metadata if single else {}, presets, policy_override)
        )
    return records


def _record(
    episode: _Episode,
    per_stamp: dict[str, dict[int, np.ndarray]],
    reader: BagReader,
    metadata: dict[str, str],
    presets: list[str],
    policy_override: str | None,
) -> EpisodeRecord:
    stamps = sorted(episode.sim_steps)
    commands = per_stamp[topics.COMMAND]
    rows: dict[str, list[np.ndarray]] = {"qpos": [], "ee": [], "action": [], "command": []}
    rewards: list[float] = []
    broken_steps: list[int] = []
    for index, stamp in enumerate(stamps):
        if stamp not in commands:
            continue  # the final observation (or a step the sim held): no command, no row
        following = stamps[index + 1] if index + 1 < len(stamps) else None
        parts = (
            per_stamp[topics.JOINT_STATES].get(stamp),
            per_stamp[topics.EE_POSES].get(stamp),
            per_stamp[topics.POLICY_ACTION].get(stamp),
            commands[stamp],
        )
        if following is None or any(part is None for part in parts):
            broken_steps.append(int(episode.sim_steps[stamp].get("step", index)))
            continue
        qpos, ee, action, command = parts
        assert qpos is not None and ee is not None and action is not None  # checked just above
        rows["qpos"].append(qpos)
        rows["ee"].append(ee)
        rows["action"].append(action)
        rows["command"].append(command)
        rewards.append(float(episode.sim_steps[following].get("reward", "nan")))

    last = episode.sim_steps[stamps[-1]] if stamps else {}
    end = episode.end or {}
    start = episode.start or {}
    success_text = end.get("success") or metadata.get("end_success") or last.get("success", "False")
    seed_text = start.get("seed") or end.get("seed") or metadata.get("seed", "-1")
    noise = (
        _known(metadata.get("noise")) or _known(metadata.get("noise_preset"))
        or (presets[0] if presets else "unknown")
    )
    policy = policy_override or _known(metadata.get("policy")) or "unknown"
    steps_claimed = end.get("steps")
    length_ok = steps_claimed is None or int(float(steps_claimed)) == len(rewards)
    claims = unmet_claims(reader, metadata)
    if end.get("reason") == payloads.RESET_REASON:
        claims.append("cut short by a reset (the episode did not reach its end)")
    if metadata.get("end_steps", str(len(rewards))) != str(len(rewards)):  # the recorder's copy of the end event
        claims.append(f"its metadata claims {metadata['end_steps']} steps, the bag holds {len(rewards)}")
    complete = reader.closed and bool(episode.end) and not broken_steps and length_ok and not claims
    info: dict[str, Any] = {
        "episode_id": episode.episode_id,
        "bag": str(reader.path),
        "reason": end.get("reason") or metadata.get("end_reason", "") or ("" if stamps else "no step recorded"),
        "bag_closed": reader.closed,
        "end_event": bool(episode.end),
        "broken_steps": broken_steps,
        "warnings": list(reader.warnings),
        "metadata": dict(reader.metadata),
    }
    if steps_claimed is not None and not length_ok:
        info["steps_claimed"] = int(float(steps_claimed))
    if claims:
        info["unmet_claims"] = claims

    def stack(name: str, width: int) -> np.ndarray:
        return np.stack(rows[name]) if rows[name] else np.zeros((0, width))

    try:
        seed = int(float(seed_text))
        success = parse_bool(success_text)
    except (ValueError, BagError) as error:
        raise BagError(f"{reader.path}: episode {episode.episode_id}: {error}") from None
    return EpisodeRecord(
        policy=policy,
        noise=noise,
        seed=seed,
        success=success,
        rewards=np.asarray(rewards, dtype=np.float64),  # (T,)
        policy_actions=stack("action", 14),  # (T, 14)
        commands=stack("command", 14),  # (T, 14)
        ee_positions=stack("ee", 6),  # (T, 6)
        qpos=stack("qpos", 14),  # (T, 14)
        complete=complete,
        info=info,
        task=_known(metadata.get("task")) or DEFAULT_TASK,
    )


def unmet_claims(reader: BagReader, metadata: dict[str, str]) -> list[str]:
    """What the bag's metadata says it holds and the MCAP data does not: ``metadata.yaml``'s
    per-topic message counts and the recorder's ``recorded:<topic>`` counts (both written when the
    bag was closed) against the messages the files hold. A bag is whole only when every claim is
    met; one that holds fewer was cut or edited afterwards. (``sent:`` counts may exceed
    ``recorded:`` in a whole bag: a message published before the recorder matched is lost to it,
    which the scorer warns about.)"""
    problems = []
    held = {name: info.message_count for name, info in reader.topics.items()}
    for name, listed in sorted(reader.metadata_counts.items()):
        if held.get(name, 0) < listed:
            problems.append(f"metadata.yaml lists {listed} messages on {name}, the bag holds {held.get(name, 0)}")
    for key, value in sorted(metadata.items()):
        if not key.startswith(topics.RECORDED_KEY_PREFIX):
            continue
        name = key[len(topics.RECORDED_KEY_PREFIX):]
        try:
            claimed = int(value)
        except ValueError:
            problems.append(f"{key} is {value!r}, not a message count")
            continue
        if held.get(name, 0) < claimed:
            problems.append(f"the recorder wrote {claimed} messages on {name}, the bag holds {held.get(name, 0)}")
    return problems


def answers_terminal_observation(record: EpisodeRecord) -> bool:
    """True when the only flaw the reader found is a command stamped with the *final*
    observation (the one after the last executed command, SIM_STEP ``done``).

    The live stack answers that observation too (the policy and noise nodes do not know it is
    the last), the sim never executes it, and :func:`acorn.bag.read_episode_records` counts it
    as a broken step (no following SIM_STEP). Such a bag is whole: closed, with its end event,
    ``T`` rows matching the end event's step count, and the one "broken" step is step ``T``.
    """
    info = record.info
    return (
        bool(info.get("bag_closed")) and bool(info.get("end_event")) and "steps_claimed" not in info
        and not info.get("unmet_claims")
        and list(info.get("broken_steps", [])) == [record.length]
    )


def read_finished(bag: Path, *, label: str, noise: str, seed: int) -> tuple[EpisodeRecord | None, str]:
    """The bag's record if it is one complete episode of ``seed``, else ``(None, why not)``.

    The record is labelled with the sweep's ``label`` and ``noise`` (the folder says which
    condition the bag belongs to; the bag's own labels are kept in ``info["metadata"]``).
    """
    try:
        records = read_episode_records(bag, policy=label)
    except (AcornError, OSError) as error:
        return None, f"unreadable: {error}"
    why = why_unfinished(records, seed)
    if why:
        return None, why
    records[0].noise = noise
    return records[0], ""


def incompleteness(record: EpisodeRecord) -> str:
    """Why the reader marked ``record`` incomplete, in words (for the warning or the ledger)."""
    info = record.info
    parts = []
    if not info.get("bag_closed", True):
        parts.append("bag not closed")
    if not info.get("end_event", True):
        parts.append("no end event")
    if info.get("broken_steps"):
        parts.append(f"{len(info['broken_steps'])} broken steps")
    if "steps_claimed" in info:
        parts.append(f"{record.length} of {info['steps_claimed']} steps")
    parts += info.get("unmet_claims", [])
    return ", ".join(parts) or "reader says incomplete"


def why_unfinished(records: list[EpisodeRecord], seed: int) -> str:
    """Why ``records`` (one bag's) are not one complete episode of ``seed``; "" when they are.

    A record whose only flaw is the answered terminal observation is marked complete here.
    """
    if len(records) != 1:
        return f"holds {len(records)} episodes, expected 1"
    record = records[0]
    if not record.complete and answers_terminal_observation(record):
        record.complete = True
        record.info["terminal_command_ignored"] = True
    if not record.complete:
        return "incomplete: " + incompleteness(record)
    if record.seed != seed:
        return f"holds seed {record.seed}, its name says {seed}"
    return ""
