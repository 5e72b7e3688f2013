"""The monitor's configuration: the node's parameter table, the stage config built from it, the
topic tables its recording and bag-close rules go by, and the loading of the references it scores
against (:mod:`acorn.deploy.monitor_stage` is the behaviour; its docstring says what each setting
does)."""

from __future__ import annotations

import math
import platform
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import Any, Final

import acorn
from acorn import topics
from acorn.bag.episodes import RECORDED_TOPICS
from acorn.deploy.modes import MODES
from acorn.deploy.monitoring import (
    HALT_METRICS,
    HaltRule,
    Thresholds,
)
from acorn.deploy.parameters import ParameterSpec, default_of, in_range, one_of
from acorn.deploy.recording import ImageRecording, parse_image_recording
from acorn.deploy.scheduling import NICE_PARAMETER, SCHEDULER_PARAMETER
from acorn.deploy.stage_log import Log
from acorn.errors import ConfigError, ReferencesError
from acorn.robot.parameters import robot_parameters
from acorn.task import DEFAULT_TASK, TASK_NAMES

#: The switch keys of the live safety topic before the episode's first chunk switch.
NO_SWITCH: Final[dict[str, object]] = {"switch_step": -1, "switch_jump": math.nan, "switch_age_ms": math.nan}
ACTION_SIGNALS: Final = ("policy", "command")

#: Recorded topics only a real-time stack publishes (recording waits for them only in real time).
REALTIME_TOPICS: Final[frozenset[str]] = frozenset({topics.COMMAND_TRAJECTORY, topics.CHUNK_SWITCH})
#: Recorded from the monitor's own publication (not subscribed).
OWN_TOPICS: Final[dict[str, str]] = {topics.SAFETY: RECORDED_TOPICS[topics.SAFETY]}
#: The topics the monitor subscribes to and records: a bag's topics (RECORDED_TOPICS, the one table
#: of them) but its own.
SUBSCRIBED_TOPICS: Final[dict[str, str]] = {name: t for name, t in RECORDED_TOPICS.items() if name not in OWN_TOPICS}
#: Lockstep: the topics with one message per executed command (the end event's ``steps``). With
#: them and the sim's own counts (its end event's ``sent:<topic>``) in, an ended episode's bag is
#: whole. A chunk (POLICY_CHUNK) comes before its step's action from the same node; assumed, not
#: counted: Fast DDS hands one writer process's samples to a reader process in order.
PER_COMMAND_TOPICS: Final = (topics.POLICY_ACTION, topics.POLICY_STATUS, topics.COMMAND, topics.NOISE_EVENT,
                             topics.SAFETY)
#: Sim topics the close does not count: the camera (best effort) and /clock (keep last 1) never
#: resend a lost sample, so waiting for one gains nothing (the bag's metadata records the loss).
#: Like a chunk, their last samples come before the end event from the same node.
UNCOUNTED_TOPICS: Final = (topics.CAMERA_IMAGE, topics.CLOCK)
#: How often [s] the node asks :meth:`MonitorStage.close_due` whether an ended episode's bag can
#: be finalised (only while one waits: a few checks per episode).
CLOSE_CHECK_S: Final = 0.005
#: The safety values /diagnostics repeats.
DIAGNOSTICS_KEYS: Final = (
    "episode_id", "step", "am_j_mean", "am_e_mean", "chunk_jump", "inference_latency_ms", "observation_age_ms",
)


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


#: safety_monitor_node's parameters.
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
    ParameterSpec("task", DEFAULT_TASK, f"ALOHA task ({', '.join(TASK_NAMES)}) the bags' metadata names", one_of(*TASK_NAMES)),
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
    ParameterSpec(
        "interface", "stack",
        "stack: the stack's own topics; robot: runs from the policy's run events, the robot's joint states, the "
        "policy's plans and the controller's trajectories (acorn.robot.run_monitor), one bag per run",
        one_of("stack", "robot"),
    ),
    *robot_parameters("robot_joint_state_topic", "robot_image_topic", "plan_topic", "controller_topic", "joint_map"),
    ParameterSpec("settle", 0.2, "robot: a step's terms are computed once a joint state this much newer has come [s] "
                                 "(a plan arriving later than this after its stamp is counted late)", in_range(0.0, 10.0)),
    NICE_PARAMETER,
    SCHEDULER_PARAMETER,
    ParameterSpec("close_quiet", 0.1, "lockstep: finalise the ended episode's bag as soon as every message it sent is in, "
                                      "or once nothing has arrived for this long [s] (close_grace stays the limit; 0: "
                                      "wait the whole grace)", in_range(0.0, 60.0)),
)

_THRESHOLD_NAMES = tuple(name for name in Thresholds.__dataclass_fields__)


def versions() -> dict[str, str]:
    """The software versions a bag's metadata names."""
    found = {"acorn_version": acorn.__version__, "python_version": platform.python_version(), "ros_distro": "jazzy"}
    for package in ("rclpy", "mujoco", "mcap"):
        try:
            found[f"{package}_version"] = importlib_metadata.version(package)
        except importlib_metadata.PackageNotFoundError:
            continue
    return found


@dataclass(frozen=True)
class RecordingConfig:
    """Where and how episodes are recorded."""

    bag_dir: Path
    images: ImageRecording
    expected_bag_bytes: int


@dataclass(frozen=True)
class MonitorStageConfig:
    """The monitor's settings (the node's parameters of the same names)."""

    thresholds: Thresholds = field(default_factory=Thresholds)
    halt: HaltRule = field(default_factory=HaltRule)
    action_signal: str = default_of(PARAMETERS, "action_signal")
    references: str = default_of(PARAMETERS, "references")
    policy_label: str = default_of(PARAMETERS, "policy_name")
    noise_label: str = default_of(PARAMETERS, "noise_preset")
    task: str = default_of(PARAMETERS, "task")
    stale_timeout_s: float = default_of(PARAMETERS, "stale_timeout")
    close_grace_s: float = default_of(PARAMETERS, "close_grace")
    # 0: the whole grace (the parameter's lockstep default is applied by from_parameters; in real
    # time the policy may still be publishing)
    close_quiet_s: float = 0.0
    recording: RecordingConfig | None = None

    @classmethod
    def from_parameters(cls, value: Callable[[str], Any]) -> MonitorStageConfig:
        """From the node's parameter values (``value(name)``); a threshold of 0 is disabled."""
        recording = None
        if value("record") and value("bag_dir"):
            recording = RecordingConfig(
                Path(value("bag_dir")), parse_image_recording(value("image_recording")),
                int(float(value("expected_bag_mb")) * 2**20),
            )
        return cls(
            thresholds=Thresholds(**{name: float(value(name)) or math.inf for name in _THRESHOLD_NAMES}),
            halt=HaltRule(enabled=bool(value("halt_enabled")), metric=value("halt_metric"),
                          threshold=float(value("halt_threshold")), steps=int(value("halt_steps"))),
            action_signal=value("action_signal"), references=value("references"),
            policy_label=value("policy_name"), noise_label=value("noise_preset"), task=value("task"),
            stale_timeout_s=float(value("stale_timeout")), close_grace_s=float(value("close_grace")),
            close_quiet_s=float(value("close_quiet")) if value("mode") == "lockstep" and value("interface") == "stack" else 0.0,
            recording=recording,
        )

    @property
    def action_topic(self) -> str:
        return topics.POLICY_ACTION if self.action_signal == "policy" else topics.COMMAND


def load_monitor(path: str, log: Log, task: str = DEFAULT_TASK) -> Any:
    """The online safety monitor over the references at ``path``; None (and a warning) without them.

    Raises:
        ReferencesError: the file is corrupt, or holds the references of another task than ``task``.
    """
    if not path:
        log("warning", "no references given: AM-J/AM-E/TDL are unavailable (NaN); recording and the "
                       "other checks still run (make references with: acorn references)")
        return None
    if not Path(path).is_file():
        log("warning", f"references file {path} does not exist: AM-J/AM-E/TDL are unavailable (NaN) "
                       "(make one with: acorn references DATASET --out FILE)")
        return None
    from acorn.data.references import TrainingReferences
    from acorn.safety.monitor import OnlineSafetyMonitor

    references = TrainingReferences.load(path)  # a corrupt file stops the node (clear error)
    if references.task != task:
        raise ReferencesError(
            f"references {path} are of task {references.task}, but this stack runs {task}: AM-J, AM-E and TDL "
            f"against another task's demonstrations mean nothing; give references of {task} "
            "(acorn references <its dataset> --out FILE)"
        )
    return OnlineSafetyMonitor(references)
