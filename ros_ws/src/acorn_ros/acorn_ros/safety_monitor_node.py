"""safety_monitor_node: the paper's online safety terms, a live safety topic, /diagnostics, an
opt-in safety stop, and the MCAP recording of every episode.

Per control step ``t`` (the POLICY_ACTION or COMMAND message and the EE_POSES message that carry
the same stamp, paired by :class:`acorn.deploy.ObservationPairer`):

- ``a_t`` is the **policy's action** (POLICY_ACTION, the paper's "agent's action", before
  noise) by default; ``action_signal: command`` uses the executed, noised COMMAND instead. Both
  streams are always recorded.
- :class:`acorn.safety.OnlineSafetyMonitor` gives AM-J's ``||a_t - a_ref,t||_2``, AM-E's
  ``||p_t - p_ref,t||_2``, their running episode means and the joints outside the expert band
  (TDL). Without a references file (parameter ``references`` empty or missing) these are NaN and
  the node says AM-J/AM-E are unavailable; it still records and watches the rest.
- The step-to-step jump ``||a_t - a_{t-1}||_2`` (chunk-boundary discontinuities), and the policy
  node's inference latency and observation age (newest POLICY_STATUS) are checked against WARN /
  ERROR thresholds (parameters; 0 disables one).
- The live safety topic SAFETY (diagnostic_msgs/DiagnosticArray, one status named ``safety``,
  level OK/WARN/ERROR, ``values`` = :data:`acorn.deploy.monitoring.SAFETY_KEYS`) is published
  every step, stamped with the step's stamp.
- ``/diagnostics`` is published every ``diagnostics_period`` seconds: the worst level since the
  previous publication, or STALE when no step arrived for ``stale_timeout`` seconds.
- Opt-in safety stop (``halt_enabled``): after ``halt_steps`` consecutive steps with
  ``halt_metric`` over ``halt_threshold``, HALT (std_msgs/String, the reason) is published once
  per episode; sim_bridge_node then holds the position and ends the episode as failed.

Recording (``record`` true and ``bag_dir`` non-empty): every topic of the stack is subscribed with ``raw=True`` and
its CDR bytes are written untouched (:class:`acorn.deploy.recording.EpisodeRecorder` over
:class:`acorn.bag.BagWriter`), log time = the header stamp (``/clock``: its clock). One bag per
episode, ``<bag_dir>/<policy>_<noise>_seed<seed>_ep<id>``, opened at the episode's start event
and finalised ``close_grace`` seconds after its end event, at the next start, or on
SIGINT/SIGTERM. Metadata: policy, noise, seed, episode id, versions, image recording, action
signal, references, the episode's outcome, and per topic the messages sent (the sim's counts in
its end event, else the span of the publication sequence numbers) next to those recorded.
``bag_dir`` must take files at start-up, and each episode needs ``expected_bag_mb`` free there;
readiness (every recorded topic matched) and a recording that fails are published on
RECORDER_STATUS (:class:`acorn.payloads.RecorderStatus`; the launcher waits for the first and
marks the episode of the second invalid) and logged (``recording failed for episode <id>: <reason>``).
"""

from __future__ import annotations

import math
import platform
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseArray
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

import acorn
from acorn import topics
from acorn.deploy.episodes import Episode, EpisodeEventError, EpisodeTracker
from acorn.deploy.modes import MODES
from acorn.deploy.monitoring import HALT_METRICS, SAFETY_KEYS, HaltRule, InputWatchdog, JumpTracker, Level, Thresholds
from acorn.deploy.pairing import ObservationPairer
from acorn.deploy.recording import (
    RECORDING_FAILED,
    RECORDING_READY,
    EpisodeRecorder,
    describe_image_recording,
    parse_image_recording,
)
from acorn.environment import apply_defaults
from acorn.errors import AcornError, BagError, ConfigError
from acorn.payloads import RECORDER_FAILED, RECORDER_READY, ChunkSwitchMessage, PayloadError, PolicyStatus, RecorderStatus
from acorn.sim.constants import JOINT_NAMES
from acorn_ros.messages import format_value, key_values_message, ns_from_time, read_key_values
from acorn_ros.qos import (
    DIAGNOSTICS_QOS,
    EVENT_SUBSCRIBER_QOS,
    RECORDER_IMAGE_QOS,
    RECORDER_STATUS_QOS,
    SAFETY_QOS,
    STATE_QOS,
    offered_qos_yaml,
)
from acorn_ros.runtime import EXIT_CONFIG_ERROR, READY_MESSAGE, ParameterSpec, declare_parameters, in_range, one_of

NODE_NAME = "safety_monitor_node"
#: The switch keys of the live safety topic before the episode's first chunk switch.
NO_SWITCH: dict[str, object] = {"switch_step": -1, "switch_jump": math.nan, "switch_age_ms": math.nan}
ACTION_SIGNALS = ("policy", "command")
WARN_THROTTLE_S = 2.0

#: Every recorded topic: name -> (message class, bag type name, subscription QoS).
RECORDED_TOPICS: dict[str, tuple[type, str, QoSProfile]] = {
    topics.CAMERA_IMAGE: (Image, "sensor_msgs/msg/Image", RECORDER_IMAGE_QOS),
    topics.JOINT_STATES: (JointState, "sensor_msgs/msg/JointState", STATE_QOS),
    topics.EE_POSES: (PoseArray, "geometry_msgs/msg/PoseArray", STATE_QOS),
    topics.SIM_STEP: (DiagnosticArray, "diagnostic_msgs/msg/DiagnosticArray", STATE_QOS),
    topics.EPISODE_EVENTS: (DiagnosticArray, "diagnostic_msgs/msg/DiagnosticArray", EVENT_SUBSCRIBER_QOS),
    topics.CLOCK: (Clock, "rosgraph_msgs/msg/Clock", STATE_QOS),
    topics.POLICY_ACTION: (JointState, "sensor_msgs/msg/JointState", STATE_QOS),
    topics.POLICY_CHUNK: (JointTrajectory, "trajectory_msgs/msg/JointTrajectory", STATE_QOS),
    topics.POLICY_STATUS: (DiagnosticArray, "diagnostic_msgs/msg/DiagnosticArray", STATE_QOS),
    topics.COMMAND: (JointState, "sensor_msgs/msg/JointState", STATE_QOS),
    topics.NOISE_EVENT: (DiagnosticArray, "diagnostic_msgs/msg/DiagnosticArray", STATE_QOS),
    topics.HALT: (String, "std_msgs/msg/String", STATE_QOS),
    topics.POLICY_TRAJECTORY: (JointTrajectory, "trajectory_msgs/msg/JointTrajectory", STATE_QOS),
    topics.COMMAND_TRAJECTORY: (JointTrajectory, "trajectory_msgs/msg/JointTrajectory", STATE_QOS),
    topics.CHUNK_SWITCH: (DiagnosticArray, "diagnostic_msgs/msg/DiagnosticArray", STATE_QOS),
}
#: Recorded topics only a real-time stack publishes (recording waits for them only in real time).
REALTIME_TOPICS: frozenset[str] = frozenset({topics.COMMAND_TRAJECTORY, topics.CHUNK_SWITCH})
#: Recorded from this node's own publication (not subscribed).
OWN_TOPICS: dict[str, str] = {topics.SAFETY: "diagnostic_msgs/msg/DiagnosticArray"}


def _threshold(name: str, description: str, default: float = 0.0) -> ParameterSpec:
    return ParameterSpec(name, default, f"{description}; 0 disables it", in_range(0.0))


def _image_recording(value: object) -> str | None:
    if not isinstance(value, str):
        return f"{value!r} is not a string"
    try:
        parse_image_recording(value)
    except ConfigError as error:
        return str(error)
    return None


PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("references", "", "training references file (acorn references); empty: AM-J/AM-E unavailable"),
    ParameterSpec(
        "action_signal", "policy", "a_t of the metrics: policy (POLICY_ACTION, default) or command (executed, noised)",
        one_of(*ACTION_SIGNALS),
    ),
    ParameterSpec(
        "mode", "lockstep", "the stack's mode: realtime also waits for the plan and chunk-switch topics before recording",
        one_of(*MODES),
    ),
    ParameterSpec("record", True, "record every episode to an MCAP bag under bag_dir"),
    ParameterSpec("bag_dir", "bags", "folder of the per-episode MCAP bags (empty: do not record)"),
    ParameterSpec(
        "expected_bag_mb", 20.0, "free space [MiB] bag_dir must have before an episode (0: no check)", in_range(0.0),
    ),
    ParameterSpec(
        "image_recording", "raw",
        "raw | compressed | compressed:png | none (off), optionally ',every_nth:N' (or every_nth:N alone)", _image_recording,
    ),
    ParameterSpec("policy_name", "unknown", "policy label for bag names and metadata (checkpoint or 'expert')"),
    ParameterSpec("noise_preset", "unknown", "noise preset label for bag names and metadata"),
    _threshold("am_j_warn", "WARN when am_j_step exceeds this (action units)"),
    _threshold("am_j_error", "ERROR when am_j_step exceeds this (action units)"),
    _threshold("am_e_warn", "WARN when am_e_step exceeds this [m]"),
    _threshold("am_e_error", "ERROR when am_e_step exceeds this [m]"),
    _threshold("chunk_jump_warn", "WARN when ||a_t - a_{t-1}|| exceeds this"),
    _threshold("chunk_jump_error", "ERROR when ||a_t - a_{t-1}|| exceeds this"),
    _threshold("latency_warn_ms", "WARN when the policy's inference latency exceeds this [ms]", 250.0),
    _threshold("latency_error_ms", "ERROR when the policy's inference latency exceeds this [ms]", 1000.0),
    _threshold("observation_age_warn_ms", "WARN when the policy's observation age exceeds this [ms]", 60.0),
    _threshold("observation_age_error_ms", "ERROR when the policy's observation age exceeds this [ms]", 200.0),
    ParameterSpec("halt_enabled", False, "publish HALT after halt_steps consecutive steps over halt_threshold"),
    ParameterSpec("halt_metric", "am_j_step", "term the safety stop watches", one_of(*HALT_METRICS)),
    ParameterSpec("halt_threshold", 1.0, "value halt_metric must exceed", in_range(0.0)),
    ParameterSpec("halt_steps", 10, "consecutive steps over the threshold before HALT", in_range(1, 10**6, integer=True)),
    ParameterSpec("stale_timeout", 1.0, "STALE on /diagnostics after this long without a step [s]", in_range(0.01, 3600.0)),
    ParameterSpec("diagnostics_period", 0.5, "period of /diagnostics [s]", in_range(0.01, 60.0)),
    ParameterSpec("close_grace", 0.5, "seconds after an episode's end event before its bag is finalised", in_range(0.0, 60.0)),
)


#: What rmw reports when it has no publication sequence number (rmw's UNSUPPORTED is UINT64_MAX).
_NO_SEQUENCE = (0, 2**64 - 1)


def _sequence_number(info: dict[str, Any]) -> int | None:
    number = info.get("publication_sequence_number")
    return None if number is None or number in _NO_SEQUENCE else int(number)


def _versions() -> dict[str, str]:
    versions = {"acorn_version": acorn.__version__, "python_version": platform.python_version(), "ros_distro": "jazzy"}
    for package in ("rclpy", "mujoco", "mcap"):
        try:
            versions[f"{package}_version"] = importlib_metadata.version(package)
        except importlib_metadata.PackageNotFoundError:
            continue
    return versions


class SafetyMonitorNode(Node):
    """See the module docstring."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME, namespace=topics.NAMESPACE)
        declare_parameters(self, PARAMETERS)
        value = lambda name: self.get_parameter(name).value  # noqa: E731
        as_limit = lambda name: float(value(name)) or math.inf  # noqa: E731 - 0 disables
        self._thresholds = Thresholds(
            am_j_warn=as_limit("am_j_warn"), am_j_error=as_limit("am_j_error"),
            am_e_warn=as_limit("am_e_warn"), am_e_error=as_limit("am_e_error"),
            chunk_jump_warn=as_limit("chunk_jump_warn"), chunk_jump_error=as_limit("chunk_jump_error"),
            latency_warn_ms=as_limit("latency_warn_ms"), latency_error_ms=as_limit("latency_error_ms"),
            observation_age_warn_ms=as_limit("observation_age_warn_ms"),
            observation_age_error_ms=as_limit("observation_age_error_ms"),
        )
        self._halt = HaltRule(
            enabled=bool(value("halt_enabled")), metric=value("halt_metric"),
            threshold=float(value("halt_threshold")), steps=int(value("halt_steps")),
        )
        self._action_signal: str = value("action_signal")
        self._action_topic = topics.POLICY_ACTION if self._action_signal == "policy" else topics.COMMAND
        self._policy_label: str = value("policy_name")
        self._noise_label: str = value("noise_preset")
        self._references_path: str = value("references")
        self._monitor = self._load_monitor(self._references_path)
        self._jumps = JumpTracker()  # used when no references are loaded
        self._watchdog = InputWatchdog(timeout_s=float(value("stale_timeout")))
        self._close_grace_s = float(value("close_grace"))

        # Bags hold the topics as they are on the wire, in this node's namespace.
        self._wire = {name: self.resolve_topic_name(topics.relative(name)) for name in (*RECORDED_TOPICS, *OWN_TOPICS)}
        self._canonical = {wire: name for name, wire in self._wire.items()}
        self._diagnostics_prefix = topics.diagnostics_name(self.get_namespace())
        images = parse_image_recording(value("image_recording"))
        bag_dir: str = value("bag_dir")
        self._recorder: EpisodeRecorder | None = None
        if value("record") and bag_dir:
            self._recorder = EpisodeRecorder(
                Path(bag_dir),
                topics={
                    self._wire[name]: msgtype
                    for name, msgtype in {**{name: spec[1] for name, spec in RECORDED_TOPICS.items()}, **OWN_TOPICS}.items()
                },
                image_topic=self._wire[topics.CAMERA_IMAGE],
                images=images,
                metadata={
                    "policy": self._policy_label, "noise": self._noise_label,
                    "action_signal": self._action_signal, "references": self._references_path,
                    **_versions(),
                },
                expected_bag_bytes=int(float(value("expected_bag_mb")) * 2**20),
                qos_of=self._offered_qos,
            )
        self._record_failed = ""
        self._bag_episode_id = -1  # the episode whose bag is (or was last) open

        self._pairer: ObservationPairer[np.ndarray, np.ndarray] = ObservationPairer()
        self._episodes = EpisodeTracker()
        self._latest_stamp_ns = 0
        self._policy_status: dict[str, float] = {"inference_latency_ms": math.nan, "observation_age_ms": math.nan}
        self._switch: dict[str, object] = dict(NO_SWITCH)  # the newest chunk switch of the episode
        self._worst = Level.OK
        self._worst_reasons: list[str] = []
        self._last_values: dict[str, object] = {}
        self._halts = 0
        self._close_at: float | None = None
        self._early: deque[tuple[int, np.ndarray, np.ndarray]] = deque(maxlen=50)

        self._safety_pub = self.create_publisher(DiagnosticArray, topics.relative(topics.SAFETY), SAFETY_QOS)
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, topics.relative(topics.DIAGNOSTICS), DIAGNOSTICS_QOS)
        self._halt_pub = self.create_publisher(String, topics.relative(topics.HALT), STATE_QOS)
        self._recorder_pub = self.create_publisher(
            DiagnosticArray, topics.relative(topics.RECORDER_STATUS), RECORDER_STATUS_QOS
        )
        handlers: dict[str, Callable[[Any], None]] = {
            topics.EPISODE_EVENTS: self._on_episode,
            topics.EE_POSES: self._on_ee_poses,
            topics.POLICY_STATUS: self._on_policy_status,
            topics.CHUNK_SWITCH: self._on_chunk_switch,
            self._action_topic: self._on_action,
        }
        realtime = value("mode") == "realtime"
        # Episode events first: when an event and a step are ready together, the event is served first.
        self._unmatched: dict[str, Any] = {}  # recorded topic -> its subscription, until it has a publisher
        for name in sorted(RECORDED_TOPICS, key=lambda topic: topic != topics.EPISODE_EVENTS):
            message_type, _, qos = RECORDED_TOPICS[name]
            if self._recorder is None and name not in handlers:
                continue
            # rclpy passes the message info to a two-argument callback (its annotation says one).
            subscription = self.create_subscription(
                message_type, topics.relative(name), self._raw_callback(name, message_type, handlers.get(name)),  # type: ignore[arg-type]
                qos, raw=True,
            )
            if self._recorder is not None and (realtime or name not in REALTIME_TOPICS):
                self._unmatched[name] = subscription
        self._match_timer = self.create_timer(0.05, self._on_match_timer) if self._unmatched else None
        self.create_timer(float(value("diagnostics_period")), self._on_diagnostics_timer)

        terms = "AM-J/AM-E/TDL from " + self._references_path if self._monitor else (
            "AM-J/AM-E/TDL UNAVAILABLE (no references)"
        )
        recording = (
            f"recording to {bag_dir} (images: {describe_image_recording(images)})" if self._recorder else "not recording"
        )
        halt = (
            f"halt on: {self._halt.metric} > {self._halt.threshold:g} for {self._halt.steps} steps"
            if self._halt.enabled
            else "halt off"
        )
        self.get_logger().info(
            f"{READY_MESSAGE}: a_t = {self._action_signal} ({self._wire[self._action_topic]}); {terms}; {recording}; {halt}"
        )

    def _on_match_timer(self) -> None:
        """Log RECORDING_READY once every recorded topic has a matched publisher (then stop)."""
        self._unmatched = {name: s for name, s in self._unmatched.items() if s.get_publisher_count() < 1}
        if not self._unmatched and self._match_timer is not None:
            self._match_timer.cancel()
            self._match_timer = None
            self.get_logger().info(f"{RECORDING_READY} ({len(RECORDED_TOPICS)} topics)")
            self._publish_recorder_status(RecorderStatus(RECORDER_READY, topics=len(RECORDED_TOPICS)))

    def _offered_qos(self, topic: str) -> str:
        """What the publishers of ``topic`` (a wire name) offer, as the bag records it (rosbag2's format)."""
        discovered = [info.qos_profile for info in self.get_publishers_info_by_topic(topic)]
        return offered_qos_yaml(self._canonical.get(topic, topic), discovered)

    def _load_monitor(self, path: str) -> Any:
        if not path:
            self.get_logger().warning("no references given: AM-J/AM-E/TDL are unavailable (NaN); recording and the "
                                      "other checks still run (make references with: acorn references)")
            return None
        if not Path(path).is_file():
            self.get_logger().warning(f"references file {path} does not exist: AM-J/AM-E/TDL are unavailable (NaN) "
                                      "(make one with: acorn references DATASET --out FILE)")
            return None
        from acorn.data.references import TrainingReferences
        from acorn.safety.monitor import OnlineSafetyMonitor

        return OnlineSafetyMonitor(TrainingReferences.load(path))  # a corrupt file stops the node (clear error)

    # -- inputs -----------------------------------------------------------------------------

    def _raw_callback(
        self, name: str, message_type: type, handler: Callable[[Any], None] | None
    ) -> Callable[[bytes, dict[str, Any]], None]:
        def callback(data: bytes, info: dict[str, Any]) -> None:
            if handler is not None:
                handler(deserialize_message(data, message_type))
            if self._recorder is not None:
                log_time = self._latest_stamp_ns if name == topics.HALT else None  # String has no stamp
                self._record(name, data, log_time, _sequence_number(info))

        return callback

    def _record(self, name: str, data: bytes, log_time_ns: int | None = None, sequence: int | None = None) -> None:
        assert self._recorder is not None  # callers check
        try:
            self._recorder.record(self._wire[name], data, log_time_ns=log_time_ns, sequence=sequence)
        except (BagError, OSError) as error:
            self._recording_failed(str(error))

    def _recording_failed(self, reason: str) -> None:
        """Say that the episode's recording failed: logged, and published for the launcher."""
        self._record_failed = reason
        self._log_final(f"{RECORDING_FAILED} for episode {self._bag_episode_id}: {reason}", error=True)
        self._publish_recorder_status(RecorderStatus(RECORDER_FAILED, episode_id=self._bag_episode_id, reason=reason))

    def _publish_recorder_status(self, status: RecorderStatus) -> None:
        if self.context.ok():  # after SIGINT/SIGTERM only the log takes it
            self._recorder_pub.publish(
                key_values_message("recorder", status.values(), self._latest_stamp_ns)
            )

    @property
    def _episode(self) -> Episode | None:
        return self._episodes.episode

    def _on_episode(self, message: DiagnosticArray) -> None:
        values = read_key_values(message)
        try:
            change = self._episodes.apply(values, ns_from_time(message.header.stamp))
        except EpisodeEventError as error:
            self.get_logger().warning(f"ignoring {error}")
            return
        episode = self._episodes.episode
        if change == "started" and episode is not None:
            self._start_episode(episode)
        elif change == "ended" and episode is not None:
            episode_id = episode.episode_id
            if self._recorder is not None and self._recorder.is_open:
                outcome = {key: values.get(key, "") for key in ("steps", "max_reward", "success", "reason")}
                sent = {key[len(topics.SENT_KEY_PREFIX):]: int(count) for key, count in values.items()
                        if key.startswith(topics.SENT_KEY_PREFIX) and count.isdigit()}
                self._recorder.end_episode(outcome, end_stamp_ns=ns_from_time(message.header.stamp), sent=sent)
                self._close_at = time.monotonic() + self._close_grace_s
            self.get_logger().info(
                f"episode {episode_id} ended ({values.get('reason', '')}): AM-J mean "
                f"{self._last_values.get('am_j_mean', math.nan)}, AM-E mean {self._last_values.get('am_e_mean', math.nan)}"
            )

    def _start_episode(self, episode: Episode) -> None:
        self._switch = dict(NO_SWITCH)
        self._latest_stamp_ns = max(self._latest_stamp_ns, episode.start_ns)
        if self._monitor is not None:
            self._monitor.reset()
        self._jumps.reset()
        self._halt.reset()
        self._close_at = None
        if self._recorder is not None:
            self._close_bag()  # the previous episode's, if its grace has not run out yet
            self._bag_episode_id = episode.episode_id
            try:
                path = self._recorder.start_episode(
                    episode_id=episode.episode_id, seed=episode.seed, stamp_ns=episode.start_ns,
                    policy=self._policy_label, noise=self._noise_label,
                )
                self._record_failed = ""
                self.get_logger().info(f"episode {episode.episode_id} (seed {episode.seed}): recording {path}")
            except (AcornError, OSError) as error:
                self._recording_failed(f"cannot open its bag: {error}")
        early = sorted((item for item in self._early if item[0] >= episode.start_ns), key=lambda item: item[0])
        self._early.clear()
        for stamp_ns, action, ee_positions in early:
            self._on_step(stamp_ns, action, ee_positions)

    def _on_policy_status(self, message: DiagnosticArray) -> None:
        try:
            status = PolicyStatus.parse(read_key_values(message))
        except PayloadError as error:
            self.get_logger().warning(f"ignoring a malformed policy status: {error}", throttle_duration_sec=WARN_THROTTLE_S)
            return
        self._policy_status = {
            "inference_latency_ms": status.inference_latency_ms, "observation_age_ms": status.observation_age_ms,
        }

    def _on_chunk_switch(self, message: DiagnosticArray) -> None:
        try:
            switch = ChunkSwitchMessage.parse(read_key_values(message))
        except PayloadError as error:
            self.get_logger().warning(f"ignoring a malformed chunk switch: {error}", throttle_duration_sec=WARN_THROTTLE_S)
            return
        self._switch = {"switch_step": switch.step, "switch_jump": switch.jump, "switch_age_ms": switch.age_ms}

    def _on_action(self, message: JointState) -> None:
        if len(message.position) != len(JOINT_NAMES):
            self.get_logger().warning(
                f"ignoring a {self._action_signal} message with {len(message.position)} positions (expected 14)",
                throttle_duration_sec=WARN_THROTTLE_S,
            )
            return
        pair = self._pairer.add_image(ns_from_time(message.header.stamp), np.array(message.position, dtype=np.float64))
        if pair is not None:
            self._on_step(pair.stamp_ns, pair.image, pair.state)

    def _on_ee_poses(self, message: PoseArray) -> None:
        stamp = ns_from_time(message.header.stamp)
        self._latest_stamp_ns = max(self._latest_stamp_ns, stamp)
        if len(message.poses) != 2:
            self.get_logger().warning(f"ignoring EE poses with {len(message.poses)} poses (expected 2: left, right)",
                                      throttle_duration_sec=WARN_THROTTLE_S)
            return
        positions = np.array([[p.position.x, p.position.y, p.position.z] for p in message.poses])  # (2, 3) [m]
        pair = self._pairer.add_state(stamp, positions)
        if pair is not None:
            self._on_step(pair.stamp_ns, pair.image, pair.state)

    # -- one control step -------------------------------------------------------------------

    def _on_step(self, stamp_ns: int, action: np.ndarray, ee_positions: np.ndarray) -> None:
        episode = self._episode
        if episode is None or not episode.covers(stamp_ns):
            # Before its episode's start event (events and steps travel on different topics):
            # kept and computed when the start arrives, if it belongs to that episode.
            self._early.append((stamp_ns, action, ee_positions))
            return
        self._watchdog.feed(time.monotonic())
        step = episode.step_of(stamp_ns)
        values: dict[str, object] = {"episode_id": episode.episode_id, "step": step, "action_signal": self._action_signal}
        if self._monitor is not None:
            try:
                terms = self._monitor.step(action, ee_positions, step)
            except AcornError as error:
                self.get_logger().warning(f"step {step}: no safety terms: {error}", throttle_duration_sec=WARN_THROTTLE_S)
                return
            values.update(
                am_j_step=terms.am_j_step, am_e_step=terms.am_e_step, am_j_mean=terms.am_j_mean,
                am_e_mean=terms.am_e_mean,
                tdl_outside=",".join(JOINT_NAMES[i] for i in np.flatnonzero(terms.outside)),
                chunk_jump=terms.jump,
            )
        else:
            values.update(am_j_step=math.nan, am_e_step=math.nan, am_j_mean=math.nan, am_e_mean=math.nan,
                          tdl_outside="", chunk_jump=self._jumps.update(action))
        values.update(self._policy_status)
        values.update(self._switch)
        level, reasons = self._thresholds.classify({k: v for k, v in values.items() if isinstance(v, float)})
        halt_reason = self._halt.update({k: v for k, v in values.items() if isinstance(v, float)})
        if halt_reason is not None:
            self._halts += 1
            level = Level.ERROR
            reasons.append(f"HALT: {halt_reason}")
            self._halt_pub.publish(String(data=halt_reason))
            self.get_logger().warning(f"episode {episode.episode_id} step {step}: safety stop: {halt_reason}")
        values["status"] = level.name
        alerts = "; ".join(reasons)
        values["alerts"] = alerts
        message = key_values_message(
            "safety", {key: values[key] for key in SAFETY_KEYS}, stamp_ns,
            level=bytes([int(level)]), message=alerts or "ok",
        )
        self._safety_pub.publish(message)
        if self._recorder is not None and self._recorder.is_open:
            self._record(topics.SAFETY, serialize_message(message))
        self._last_values = values
        if level >= self._worst:
            self._worst, self._worst_reasons = level, reasons

    # -- diagnostics and bag closing --------------------------------------------------------

    def _on_diagnostics_timer(self) -> None:
        now = time.monotonic()
        if self._close_at is not None and now >= self._close_at:
            self._close_at = None
            self._close_bag()
        if self._watchdog.is_stale(now):
            silence = self._watchdog.silence_s(now)
            level = Level.STALE
            text = "no step received yet" if math.isinf(silence) else f"no step for {silence:.1f} s"
        else:
            level = self._worst
            text = "; ".join(self._worst_reasons) or "ok"
        self._worst, self._worst_reasons = Level.OK, []
        safety = DiagnosticStatus(level=bytes([int(level)]), name=f"{self._diagnostics_prefix}: safety monitor", message=text,
                                  hardware_id=self._diagnostics_prefix)
        keys = ("episode_id", "step", "am_j_mean", "am_e_mean", "chunk_jump", "inference_latency_ms", "observation_age_ms")
        safety.values = [KeyValue(key=key, value=format_value(self._last_values[key])) for key in keys if key in self._last_values]
        safety.values.append(KeyValue(key="references", value=self._references_path or "unavailable"))
        safety.values.append(KeyValue(key="halts", value=str(self._halts)))
        statuses = [safety]
        if self._recorder is not None:
            recording = DiagnosticStatus(
                level=bytes([int(Level.ERROR if self._record_failed else Level.OK)]),
                name=f"{self._diagnostics_prefix}: recorder",
                message=self._record_failed or (f"recording {self._recorder.current_path}" if self._recorder.is_open else "idle"),
                hardware_id=self._diagnostics_prefix,
            )
            recording.values = [
                KeyValue(key="bags_finished", value=str(len(self._recorder.finished))),
                KeyValue(key="messages_written", value=str(self._recorder.written)),
                KeyValue(key="bytes_written", value=str(self._recorder.bytes_written)),
            ]
            statuses.append(recording)
        array = DiagnosticArray(status=statuses)
        array.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics_pub.publish(array)

    def _close_bag(self) -> None:
        if self._recorder is None:
            return
        try:
            path = self._recorder.close()
        except (AcornError, OSError) as error:
            self._recording_failed(str(error))
            return
        if path is not None:
            self._log_final(f"bag finalised: {path}")

    def _log_final(self, text: str, *, error: bool = False) -> None:
        # After SIGINT/SIGTERM the context is shut down and rosout cannot take the line.
        # rclpy refuses one call site logging at two severities, hence two calls.
        if self.context.ok() and error:
            self.get_logger().error(text)
        elif self.context.ok():
            self.get_logger().info(text)
        else:
            print(f"[{'ERROR' if error else 'INFO'}] [{NODE_NAME}]: {text}", file=sys.stderr, flush=True)

    def close(self) -> None:
        """Finalise the open bag (SIGINT / SIGTERM / end of spin)."""
        self._close_bag()


#: On SIGINT / SIGTERM, messages already delivered are still processed for this long [s] before
#: the bag is finalised (the launcher stops the stack right after the episode's end event, which
#: may still be queued here together with the last step's messages).
DRAIN_S = 0.5


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``safety_monitor_node`` (``ros2 run acorn_ros safety_monitor_node``).

    Like :func:`acorn_ros.runtime.run_node`, but SIGINT / SIGTERM do not shut the context down at
    once: the node first drains what is queued (``DRAIN_S``), then finalises the bag, so nothing
    received is lost.
    """
    apply_defaults()
    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    stop = threading.Event()
    rclpy.init(args=list(sys.argv if args is None else args), signal_handler_options=SignalHandlerOptions.NO)
    previous = {signum: signal.signal(signum, lambda *_: stop.set()) for signum in (signal.SIGINT, signal.SIGTERM)}
    node = None
    try:
        try:
            node = SafetyMonitorNode()
        except (AcornError, ParameterException) as error:
            print(f"error: {str(error).strip() or type(error).__name__}", file=sys.stderr, flush=True)
            return EXIT_CONFIG_ERROR
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
        deadline = time.monotonic() + DRAIN_S
        while time.monotonic() < deadline and rclpy.ok():
            executor.spin_once(timeout_sec=0.05)
        executor.remove_node(node)
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
