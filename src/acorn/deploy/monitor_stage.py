"""The monitor stage: what safety_monitor_node does, without ROS.

Per control step ``t`` (the action and the end-effector poses that carry the same stamp, paired by
:class:`acorn.deploy.ObservationPairer`):

- ``a_t`` is the **policy's action** (POLICY_ACTION, the paper's "agent's action", before noise)
  by default; ``action_signal: command`` uses the executed, noised COMMAND instead. Both streams
  are always recorded.
- :class:`acorn.safety.OnlineSafetyMonitor` gives AM-J's ``||a_t - a_ref,t||_2``, AM-E's
  ``||p_t - p_ref,t||_2``, their running episode means and the joints outside the expert band
  (TDL). Without a references file these are NaN and the stage says AM-J/AM-E are unavailable;
  it still records and watches the rest.
- The step-to-step jump ``||a_t - a_{t-1}||_2`` (chunk-boundary discontinuities), and the policy's
  inference latency and observation age (newest POLICY_STATUS) are checked against WARN / ERROR
  thresholds (0 disables one).
- Every step gives one safety record (:func:`acorn.deploy.monitoring.safety_fields`, level
  OK/WARN/ERROR, the alerts), stamped with the step's stamp: the live safety topic.
- :meth:`MonitorStage.diagnostics` gives the worst level since its previous call, or STALE when no
  step arrived for ``stale_timeout`` seconds, and the recorder's state.
- Opt-in safety stop (``halt_enabled``): after ``halt_steps`` consecutive steps with
  ``halt_metric`` over ``halt_threshold``, a halt (the reason) goes out once per episode; the sim
  then holds the position and ends the episode as failed.

Recording (``record`` true and ``bag_dir`` non-empty): every topic of the stack arrives as its CDR
bytes (:meth:`MonitorStage.raw`) and is written untouched (:class:`EpisodeRecorder` over
:class:`acorn.bag.BagWriter`), log time = the header stamp (``/clock``: its clock). One bag per
episode, ``<bag_dir>/<policy>_<noise>_seed<seed>_ep<id>``, opened at the episode's start event and
finalised ``close_grace`` seconds after its end event (in lockstep sooner: as soon as every
message the episode sent is in, :data:`PER_COMMAND_TOPICS` and the sim's counts in its end event,
or, for an end event without a step count, once nothing has arrived for ``close_quiet`` seconds,
the loop being still until the next reset), at the next start, or at :meth:`close`.
Metadata: policy, noise, seed, episode id, versions, image recording, action signal, references,
the episode's outcome, and per topic the messages sent (the sim's counts in its end event, else
the span of the publication sequence numbers) next to those recorded. ``bag_dir`` must take files
at start-up, and each episode needs ``expected_bag_mb`` free there; a recording that fails goes
out as :class:`acorn.payloads.RecorderStatus` ``failed`` and is logged (``recording failed for
episode <id>: <reason>``).
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from acorn import topics
from acorn.bag.episodes import RECORDED_TOPICS
from acorn.deploy.episodes import Episode, EpisodeTracker
from acorn.deploy.monitor_config import (
    DIAGNOSTICS_KEYS,
    NO_SWITCH,
    PER_COMMAND_TOPICS,
    UNCOUNTED_TOPICS,
    MonitorStageConfig,
    load_monitor,
    versions,
)
from acorn.deploy.monitoring import (
    InputWatchdog,
    JumpTracker,
    Level,
    safety_fields,
    tdl_fields,
)
from acorn.deploy.pairing import ObservationPairer
from acorn.deploy.recording import RECORDING_FAILED, EpisodeRecorder
from acorn.deploy.stage_log import Log, Throttle
from acorn.errors import AcornError, BagError
from acorn.payloads import RECORDER_FAILED, ChunkSwitchMessage, PayloadError, PolicyStatus, RecorderStatus, format_value
from acorn.sim.constants import JOINT_NAMES


@dataclass(frozen=True)
class DiagnosticsEntry:
    """One status of /diagnostics: level, which part (``safety monitor`` or ``recorder``), text, values."""

    level: Level
    part: str
    message: str
    values: dict[str, str]


class MonitorOutputs(Protocol):
    """Where the monitor stage's results go."""

    def safety(self, stamp_ns: int, values: dict[str, object], level: Level, alerts: str) -> None:
        """One step's safety record (``values``: the fields of :func:`acorn.deploy.monitoring.safety_fields`)."""

    def halt(self, reason: str) -> None:
        """The safety stop fired."""

    def recorder_status(self, status: RecorderStatus, stamp_ns: int) -> None:
        """Recording is ready, or an episode's recording failed."""


class MonitorStage:
    """See the module docstring."""

    def __init__(
        self, config: MonitorStageConfig, outputs: MonitorOutputs, log: Log, *,
        wire: Mapping[str, str] | None = None, qos_of: Callable[[str], str] | None = None,
        recorded: Mapping[str, str] = RECORDED_TOPICS, image_topic: str = topics.CAMERA_IMAGE,
        metadata: Mapping[str, str] | None = None,
    ) -> None:
        """``recorded``: the topics a bag holds (canonical name -> type; ``wire``: their names on the
        wire), ``image_topic`` the camera among them, ``metadata`` added to every bag's (the robot
        mode's: :mod:`acorn.robot.run_monitor`)."""
        self.config = config
        self._outputs = outputs
        self._log = log
        self._throttle = Throttle()
        self._monitor = load_monitor(config.references, log, config.task)
        self._jumps = JumpTracker()  # used when no references are loaded
        self._halt = dataclasses.replace(config.halt)  # its own run count (the config's stays fresh)
        self._watchdog = InputWatchdog(timeout_s=config.stale_timeout_s)
        # Bags hold the topics as they are on the wire.
        self.wire = {name: (wire or {}).get(name, name) for name in recorded}
        self.recorder: EpisodeRecorder | None = None
        if config.recording is not None:
            recording = config.recording
            self.recorder = EpisodeRecorder(
                recording.bag_dir,
                topics={self.wire[name]: msgtype for name, msgtype in recorded.items()},
                image_topic=self.wire[image_topic], images=recording.images,
                metadata={"policy": config.policy_label, "noise": config.noise_label, "task": config.task,
                          "action_signal": config.action_signal, "references": config.references, **versions(),
                          **(metadata or {})},
                expected_bag_bytes=recording.expected_bag_bytes, qos_of=qos_of,
            )
        self._record_failed = ""
        self._bag_episode_id = -1  # the episode whose bag is (or was last) open
        self._pairer: ObservationPairer[np.ndarray, np.ndarray] = ObservationPairer()
        self._episodes = EpisodeTracker()
        self.latest_stamp_ns = 0
        self._policy_status: dict[str, float] = {"inference_latency_ms": math.nan, "observation_age_ms": math.nan}
        self._switch: dict[str, object] = dict(NO_SWITCH)  # the newest chunk switch of the episode
        self._worst = Level.OK
        self._worst_reasons: list[str] = []
        self.last_values: dict[str, object] = {}
        self._safety_fields = safety_fields()
        self.halts = 0
        self._close_at: float | None = None
        self._expected: dict[str, int] = {}  # lockstep, an ended episode: wire topic -> messages it sent
        self._last_arrival_s = -math.inf  # when the newest recorded message (or the end event) arrived
        self._early: deque[tuple[int, np.ndarray, np.ndarray]] = deque(maxlen=50)

    @property
    def has_references(self) -> bool:
        return self._monitor is not None

    @property
    def recording(self) -> bool:
        """Whether a bag is open (own publications are recorded only then)."""
        return self.recorder is not None and self.recorder.is_open

    # -- recording --------------------------------------------------------------------------

    def raw(self, name: str, data: bytes, sequence: int | None = None, now_s: float | None = None) -> None:
        """The CDR bytes of one message of the recorded topic ``name`` (canonical), arrived at
        ``now_s`` (monotonic; for ``close_quiet``)."""
        if now_s is not None:
            self._last_arrival_s = max(self._last_arrival_s, now_s)
        if self.recorder is not None:
            log_time = self.latest_stamp_ns if name == topics.HALT else None  # String has no stamp
            self.record(name, data, log_time, sequence)

    def record(self, name: str, data: bytes, log_time_ns: int | None = None, sequence: int | None = None) -> None:
        assert self.recorder is not None  # callers check
        try:
            self.recorder.record(self.wire[name], data, log_time_ns=log_time_ns, sequence=sequence)
        except (BagError, OSError) as error:
            self._recording_failed(str(error))

    def _recording_failed(self, reason: str) -> None:
        self._record_failed = reason
        self._log("error", f"{RECORDING_FAILED} for episode {self._bag_episode_id}: {reason}")
        self._outputs.recorder_status(RecorderStatus(RECORDER_FAILED, episode_id=self._bag_episode_id, reason=reason),
                                      self.latest_stamp_ns)

    def close_bag(self) -> None:
        """Finalise the open bag, if any (its grace ran out, a new episode, shutdown)."""
        if self.recorder is None:
            return
        try:
            path = self.recorder.close()
        except (AcornError, OSError) as error:
            self._recording_failed(str(error))
            return
        if path is not None:
            self._log("info", f"bag finalised: {path}")

    # -- inputs -----------------------------------------------------------------------------

    def episode_event(self, values: Mapping[str, str], stamp_ns: int, now_s: float) -> None:
        change = self._episodes.follow(values, stamp_ns, self._log)
        episode = self._episodes.episode
        if change == "started" and episode is not None:
            self._start_episode(episode, now_s)
        elif change == "ended" and episode is not None:
            if self.recorder is not None and self.recorder.is_open:
                outcome = {key: values.get(key, "") for key in ("steps", "max_reward", "success", "reason")}
                sent = {key[len(topics.SENT_KEY_PREFIX):]: int(count) for key, count in values.items()
                        if key.startswith(topics.SENT_KEY_PREFIX) and count.isdigit()}
                self.recorder.end_episode(outcome, end_stamp_ns=stamp_ns, sent=sent)
                self._close_at = now_s + self.config.close_grace_s
                steps = values.get("steps", "")
                uncounted = {self.wire.get(name, name) for name in UNCOUNTED_TOPICS}
                counted = {topic: count for topic, count in sent.items() if topic not in uncounted}
                self._expected = {**counted, **{self.wire[name]: int(steps) for name in PER_COMMAND_TOPICS}} if (
                    self.config.close_quiet_s > 0 and steps.isdigit()) else {}
                self._last_arrival_s = max(self._last_arrival_s, now_s)
            self._log("info", f"episode {episode.episode_id} ended ({values.get('reason', '')}): AM-J mean "
                              f"{self.last_values.get('am_j_mean', math.nan)}, AM-E mean "
                              f"{self.last_values.get('am_e_mean', math.nan)}")

    def _start_episode(self, episode: Episode, now_s: float) -> None:
        self._switch = dict(NO_SWITCH)
        self.latest_stamp_ns = max(self.latest_stamp_ns, episode.start_ns)
        if self._monitor is not None:
            self._monitor.reset()
        self._jumps.reset()
        self._halt.reset()
        self._close_at = None
        self._expected = {}
        if self.recorder is not None:
            self.close_bag()  # the previous episode's, if its grace has not run out yet
            self._bag_episode_id = episode.episode_id
            try:
                path = self.recorder.start_episode(
                    episode_id=episode.episode_id, seed=episode.seed, stamp_ns=episode.start_ns,
                    policy=self.config.policy_label, noise=self.config.noise_label,
                )
                self._record_failed = ""
                self._log("info", f"episode {episode.episode_id} (seed {episode.seed}): recording {path}")
            except (AcornError, OSError) as error:
                self._recording_failed(f"cannot open its bag: {error}")
        early = sorted((item for item in self._early if item[0] >= episode.start_ns), key=lambda item: item[0])
        self._early.clear()
        for stamp_ns, action, ee_positions in early:
            self._step(stamp_ns, action, ee_positions, now_s)

    def policy_status(self, values: Mapping[str, str]) -> None:
        try:
            status = PolicyStatus.parse(values)
        except PayloadError as error:
            self._warn("policy_status", f"ignoring a malformed policy status: {error}")
            return
        self._policy_status = {
            "inference_latency_ms": status.inference_latency_ms, "observation_age_ms": status.observation_age_ms,
        }

    def chunk_switch(self, values: Mapping[str, str]) -> None:
        try:
            switch = ChunkSwitchMessage.parse(values)
        except PayloadError as error:
            self._warn("chunk_switch", f"ignoring a malformed chunk switch: {error}")
            return
        self._switch = {"switch_step": switch.step, "switch_jump": switch.jump, "switch_age_ms": switch.age_ms}

    def action(self, stamp_ns: int, positions: np.ndarray, now_s: float) -> None:
        if len(positions) != len(JOINT_NAMES):
            self._warn("action", f"ignoring a {self.config.action_signal} message with {len(positions)} positions "
                                 f"(expected {len(JOINT_NAMES)})")
            return
        pair = self._pairer.add_image(stamp_ns, np.asarray(positions, dtype=np.float64))
        if pair is not None:
            self._step(pair.stamp_ns, pair.image, pair.state, now_s)

    def ee_poses(self, stamp_ns: int, positions: np.ndarray, now_s: float) -> None:
        """The end-effector positions ``(n, 3)`` [m] of one step (n must be 2: left, right)."""
        self.latest_stamp_ns = max(self.latest_stamp_ns, stamp_ns)
        if len(positions) != 2:
            self._warn("ee_poses", f"ignoring EE poses with {len(positions)} poses (expected 2: left, right)")
            return
        pair = self._pairer.add_state(stamp_ns, np.asarray(positions, dtype=np.float64))
        if pair is not None:
            self._step(pair.stamp_ns, pair.image, pair.state, now_s)

    def _warn(self, kind: str, text: str) -> None:
        if self._throttle.allows(kind):
            self._log("warning", text)

    # -- one control step -------------------------------------------------------------------

    def _step(self, stamp_ns: int, action: np.ndarray, ee_positions: np.ndarray, now_s: float) -> None:
        episode = self._episodes.episode
        if episode is None or not episode.holds(stamp_ns):
            # Before its episode's start event (events and steps travel on different topics):
            # kept and computed when the start arrives, if it belongs to that episode. A step
            # that arrives after its episode's end event is still that episode's (holds).
            self._early.append((stamp_ns, action, ee_positions))
            return
        self._watchdog.feed(now_s)
        step = episode.step_of(stamp_ns)
        values: dict[str, object] = {"episode_id": episode.episode_id, "step": step,
                                     "action_signal": self.config.action_signal}
        if self._monitor is not None:
            try:
                terms = self._monitor.step(action, ee_positions, step)
            except AcornError as error:
                self._warn("terms", f"step {step}: no safety terms: {error}")
                return
            values.update(
                am_j_step=terms.am_j_step, am_e_step=terms.am_e_step, am_j_mean=terms.am_j_mean,
                am_e_mean=terms.am_e_mean, chunk_jump=terms.jump, **tdl_fields(terms.outside),
            )
        else:
            values.update(am_j_step=math.nan, am_e_step=math.nan, am_j_mean=math.nan, am_e_mean=math.nan,
                          chunk_jump=self._jumps.update(action), **tdl_fields(np.zeros(len(JOINT_NAMES), dtype=bool)))
        values.update(self._policy_status)
        values.update(self._switch)
        numbers = {k: v for k, v in values.items() if isinstance(v, float)}
        level, reasons = self.config.thresholds.classify(numbers)
        halt_reason = self._halt.update(numbers)
        if halt_reason is not None:
            self.halts += 1
            level = Level.ERROR
            reasons.append(f"HALT: {halt_reason}")
            self._outputs.halt(halt_reason)
            self._log("warning", f"episode {episode.episode_id} step {step}: safety stop: {halt_reason}")
        values["level"] = int(level)
        values["alerts"] = alerts = "; ".join(reasons)
        self._outputs.safety(stamp_ns, {key: values[key] for key in self._safety_fields}, level, alerts)
        self.last_values = values
        if level >= self._worst:
            self._worst, self._worst_reasons = level, reasons

    # -- diagnostics ------------------------------------------------------------------------

    @property
    def close_pending(self) -> bool:
        """True while an ended episode's bag waits to be finalised (:meth:`close_due`)."""
        return self._close_at is not None

    def close_due(self, now_s: float) -> None:
        """Finalise the ended episode's bag once its ``close_grace`` has run out, or (lockstep)
        every message the episode sent is in (:attr:`bag_whole`), or, when its end event gave no
        step count, nothing has arrived for ``close_quiet`` (the node calls this every
        CLOSE_CHECK_S while :attr:`close_pending`: the launcher waits for the bag before the
        next episode)."""
        if self._close_at is None:
            return
        # Quiet is no sign of a whole bag when the end event said what is still missing: a reliable
        # sample lost on the way holds back every later one of its topic until it is resent.
        quiet = self.config.close_quiet_s if not self._expected else 0.0
        if now_s >= self._close_at or self.bag_whole or (quiet > 0 and now_s - self._last_arrival_s >= quiet):
            self._close_at = None
            self._expected = {}
            self.close_bag()

    @property
    def bag_whole(self) -> bool:
        """Lockstep, an ended episode: its bag holds as many messages of every topic the episode
        sent as it sent (the sim's counts, and one per command on :data:`PER_COMMAND_TOPICS`)."""
        recorder = self.recorder
        return bool(self._expected) and recorder is not None and all(
            recorder.received(topic) >= count for topic, count in self._expected.items())

    def diagnostics(self, now_s: float) -> list[DiagnosticsEntry]:
        """The periodic report (and the bag closing whose grace ran out): the worst level since
        the previous report, or STALE without steps; the recorder's state when recording."""
        self.close_due(now_s)
        if self._watchdog.is_stale(now_s):
            silence = self._watchdog.silence_s(now_s)
            level = Level.STALE
            text = "no step received yet" if math.isinf(silence) else f"no step for {silence:.1f} s"
        else:
            level = self._worst
            text = "; ".join(self._worst_reasons) or "ok"
        self._worst, self._worst_reasons = Level.OK, []
        values = {key: format_value(self.last_values[key]) for key in DIAGNOSTICS_KEYS if key in self.last_values}
        values["references"] = self.config.references or "unavailable"
        values["halts"] = str(self.halts)
        entries = [DiagnosticsEntry(level, "safety monitor", text, values)]
        if self.recorder is not None:
            recorder = self.recorder
            message = self._record_failed or (f"recording {recorder.current_path}" if recorder.is_open else "idle")
            entries.append(DiagnosticsEntry(
                Level.ERROR if self._record_failed else Level.OK, "recorder", message,
                {"bags_finished": str(len(recorder.finished)), "messages_written": str(recorder.written),
                 "bytes_written": str(recorder.bytes_written)},
            ))
        return entries
