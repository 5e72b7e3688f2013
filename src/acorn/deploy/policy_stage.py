# Over 400 lines: the policy node's whole behaviour without ROS (lockstep and real time share the
# episode and pairing state); its parameter table and runners live in their own modules.
"""The policy stage: what acorn_policy_node does, without ROS.

Inputs are the camera frame and the joint state of each observation (paired by their shared
sim-time stamp, :class:`acorn.deploy.ObservationPairer`), the sim's SIM_STEP and EPISODE_EVENTS
payloads and the sim clock; each paired observation is answered with one 14-D action stamped
with the observation's stamp. Each computed chunk is also handed out (the chunk's anchor
observation stamp, row i for step anchor + i), and every answered step gets a
:class:`acorn.payloads.PolicyStatus` (latency, observation age, queue depth, stale
observations, episode_id, step, and the counters refused_images, refused_joint_states,
waiting_steps, failed_inferences). A failed inference is logged and the step left unanswered,
except an :class:`~acorn.errors.InferenceError` (a non-finite chunk: corrupt weights fail every
step alike), which is raised, so that the node exits with it instead of the episode stalling.

Modes:

- ``lockstep``: chunks are computed synchronously when the plan needs one (every
  ``n_action_steps``, or every step with temporal ensembling): the run is deterministic. A step
  whose action is already planned is answered from its joint state alone, without waiting for
  (or needing) its camera frame, so the sim may render only the frames a new chunk is computed
  from (its ``image_period``); a step that needs a chunk but for which the sim says no frame
  comes (SIM_STEP ``image`` false) is logged as an error naming the fix. A re-sent observation
  (the sim's, while it waits) of the step last answered gets the same action again, not a new
  inference: an action published before the noise node's subscription matched is lost for good.
- ``realtime``: chunks are computed ahead in a worker thread (:class:`acorn.deploy.RealtimeRunner`)
  from the newest paired observation, so an input never waits for an inference. Every joint
  state of the episode is answered with its step's planned action, also when its camera frame
  was lost (the frame only matters for the next chunk). Observations older than
  ``max_observation_age`` (sim clock) are not acted on, warned about and counted. Until the
  episode's first chunk lands no action is given (the sim holds its position); a later step no
  plan covers (a chunk landed late: the sim holds and counts the step missed) gets the last
  action again, counted in ``waiting_steps``, so the episode's record stays whole. Each new
  chunk's plan (from its anchor to its end, ensembled with the older chunks when ensembling)
  goes out as a trajectory.

Episodes: the plan is reset and the policy re-seeded on each episode ``start`` (the scripted
expert plans from the episode seed). Observations are only acted on inside an episode whose
start stamp they do not precede; one that pairs before its start event arrives is held and
answered when the event comes. Once SIM_STEP payloads arrive, an observation is answered only
when its SIM_STEP is in, and the terminal one (``done``) is not answered at all, so the action
stream is the same whatever the arrival order.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from acorn import topics
from acorn.deploy.episodes import Episode, EpisodeTracker
from acorn.deploy.modes import MODES
from acorn.deploy.pairing import ObservationPairer, Pair
from acorn.deploy.parameters import ParameterSpec, default_of, in_range, one_of
from acorn.deploy.replanning import SETTLING_SAMPLES
from acorn.deploy.runner import Chunk, LockstepRunner, RealtimeRunner, StepResult
from acorn.deploy.scheduling import NICE_PARAMETER, SCHEDULER_PARAMETER
from acorn.deploy.stage_log import Log, Throttle
from acorn.deploy.staleness import StalenessGate
from acorn.errors import InferenceError
from acorn.payloads import PayloadError, PolicyStatus, SimStep
from acorn.policy.device import DEVICE_HELP, device_spec_problem
from acorn.robot.parameters import robot_parameters
from acorn.sim.constants import DT_NS, JOINT_NAMES
from acorn.task import DEFAULT_TASK, IMAGE_HEIGHT, IMAGE_WIDTH, TASK_NAMES


def _topic_name(value: object) -> str | None:
    if not isinstance(value, str) or not value.strip("/") or " " in value or "//" in value:
        return f"{value!r} is not a topic name (absolute, or relative to the node's namespace)"
    return None


def _policy_spec(value: object) -> str | None:
    if not isinstance(value, str) or not value.strip():
        return "give a checkpoint folder (ours or LeRobot's) or 'expert'"
    return None


#: acorn_policy_node's parameters (the two topic names are relative to the node's namespace).
PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("policy", "expert", "checkpoint folder (ours or LeRobot's) or 'expert'", _policy_spec),
    ParameterSpec("task", DEFAULT_TASK, f"ALOHA task ({', '.join(TASK_NAMES)}): what the expert scripts", one_of(*TASK_NAMES)),
    ParameterSpec("mode", "lockstep", "lockstep (synchronous, deterministic) or realtime (worker thread)", one_of(*MODES)),
    ParameterSpec("image_topic", topics.relative(topics.CAMERA_IMAGE), "camera image topic (sensor_msgs/Image, rgb8)", _topic_name),
    ParameterSpec(
        "joint_state_topic", topics.relative(topics.JOINT_STATES), "joint state topic (sensor_msgs/JointState, 14 joints)",
        _topic_name,
    ),
    ParameterSpec("image_height", IMAGE_HEIGHT, "expected camera frame height [px]", in_range(1, 4096, integer=True)),
    ParameterSpec("image_width", IMAGE_WIDTH, "expected camera frame width [px]", in_range(1, 4096, integer=True)),
    ParameterSpec(
        "max_observation_age", 0.1,
        "realtime: observations older than this on the sim clock are not acted on [s]", in_range(0.001, 3600.0),
    ),
    ParameterSpec(
        "temporal_ensemble_coeff", -1.0,
        "m of ACT's ensembling weights exp(-m i) (>= 0 turns ensembling on; < 0 keeps the checkpoint's setting)",
        in_range(-1.0, 100.0),
    ),
    ParameterSpec(
        "device", "cpu", f"{DEVICE_HELP}; a GPU torch does not see stops the node at start-up", device_spec_problem
    ),
    ParameterSpec(
        "initial_latency", 0.2,
        f"realtime: inference latency assumed until {SETTLING_SAMPLES} are measured, and a floor for them [s] (sets how "
        "early the next chunk is asked for; the warm-up's latency raises it)",
        in_range(0.0, 10.0),
    ),
    ParameterSpec(
        "margin_steps", 2, "realtime: extra steps of lead when asking for the next chunk", in_range(0, 1000, integer=True)
    ),
    ParameterSpec(
        "replan_threshold", -1,
        "realtime: ask for the next chunk when this many planned steps are left "
        "(-1: automatic, the p99 of the measured inference latency in steps + margin_steps)",
        in_range(-1, 10**6, integer=True),
    ),
    NICE_PARAMETER,
    SCHEDULER_PARAMETER,
    ParameterSpec(
        "torch_threads", 0, "torch intra-op threads (0: torch's default, one per core)", in_range(0, 256, integer=True)
    ),
    ParameterSpec(
        "interface", "stack",
        "stack: the stack's own topics; robot: only a robot's standard interfaces (joint states, a camera, a "
        "JointTrajectory controller; runs started and stopped by the ~/start_run and ~/stop_run services; "
        "acorn.robot.policy_run)",
        one_of("stack", "robot"),
    ),
    *robot_parameters("controller_topic", "robot_joint_state_topic", "robot_image_topic", "joint_map"),
    ParameterSpec("run_max_steps", 400, "robot: a run's time limit [control steps of 20 ms]", in_range(1, 10**7, integer=True)),
    ParameterSpec("start_tolerance", 0.15, "robot: largest joint deviation from the start pose a run starts at",
                  in_range(0.0, 10.0)),
    ParameterSpec("replan_steps", 25, "robot: steps after a chunk's observation when the next chunk is inferred "
                                      "(-1: adapted to the measured latency, acorn.robot.policy_run)",
                  in_range(-1, 10**6, integer=True)),
    ParameterSpec("execute_steps", 25, "robot, replan_steps -1: how many of a chunk's first points are executed",
                  in_range(1, 10**6, integer=True)),
    ParameterSpec(
        "warmup", True,
        "run one inference on a blank observation at start-up (the first torch call is ~10x slower); its latency "
        "raises the realtime initial estimate (initial_latency) when longer",
    ),
)


class PolicyOutputs(Protocol):
    """Where the policy stage's results go (a node publishes them; the in-process loop takes them)."""

    def action(self, stamp_ns: int, action: np.ndarray) -> None:
        """The ``(14,)`` action answering the observation stamped ``stamp_ns``."""

    def chunk(self, stamp_ns: int, actions: np.ndarray) -> None:
        """A new ``(k, 14)`` chunk, stamped with the observation it came from."""

    def trajectory(self, stamp_ns: int, actions: np.ndarray) -> None:
        """Real time: the plan a new chunk makes, ``(k, 14)`` for steps anchor, anchor + 1, ..."""

    def status(self, stamp_ns: int, status: PolicyStatus) -> None:
        """The status of one answered (or refused) step."""


@dataclass(frozen=True)
class PolicyStageConfig:
    """How the stage runs its policy (the node's parameters of the same names)."""

    mode: str = default_of(PARAMETERS, "mode")
    max_observation_age_s: float = default_of(PARAMETERS, "max_observation_age")
    temporal_ensemble_coeff: float | None = None  # None: the checkpoint's own setting (the parameter's -1)
    initial_latency_s: float = default_of(PARAMETERS, "initial_latency")
    margin_steps: int = default_of(PARAMETERS, "margin_steps")
    replan_threshold: int | None = None  # None: automatic
    label: str = "expert"  # the policy spec, the text of every status
    task: str = default_of(PARAMETERS, "task")  # whose object poses the privileged expert plans from


@dataclass(frozen=True)
class StateHalf:
    """The joint-state half of an observation."""

    qpos: np.ndarray  # (14,)
    qvel: np.ndarray  # (14,)


def blank_observation(height: int, width: int) -> Any:
    """A zero observation of the given frame size (warm-up inference)."""
    from acorn.sim import Observation

    zeros = np.zeros(len(JOINT_NAMES))
    return Observation(qpos=zeros, qvel=zeros, image=np.zeros((height, width, 3), np.uint8),
                       ee_positions=np.zeros((2, 3)), step=0, object_pose=np.zeros(7))


def warm_up(policy: object, height: int, width: int) -> float | None:
    """One chunk prediction on a blank observation (chunking policies only); its latency [s].

    The first forward pass of a torch model allocates and initialises kernels and takes several
    times a normal one; doing it at start-up keeps it out of the first episode.
    """
    if not hasattr(getattr(policy, "config", None), "n_action_steps"):
        return None  # the expert plans per episode; nothing to warm
    blank = blank_observation(height, width)
    policy.predict_action_chunk(blank)  # type: ignore[attr-defined]  # the slow first call
    started = time.perf_counter()
    policy.predict_action_chunk(blank)  # type: ignore[attr-defined]
    return time.perf_counter() - started


def _inference_error(error: BaseException) -> InferenceError | None:
    """The :class:`InferenceError` that ``error`` is or was caused by (the real-time runner
    re-raises a worker's error as a RuntimeError caused by it), or None."""
    cause: BaseException | None = error
    for _ in range(8):  # a chain is one or two long; the bound keeps a cyclic one finite
        if cause is None or isinstance(cause, InferenceError):
            return cause
        cause = cause.__cause__
    return None


class PolicyStage:
    """See the module docstring."""

    def __init__(self, policy: object, config: PolicyStageConfig, outputs: PolicyOutputs, log: Log) -> None:
        self.config = config
        self._outputs = outputs
        self._log = log
        self._throttle = Throttle()
        self._realtime = config.mode == "realtime"
        self._runner: LockstepRunner | RealtimeRunner
        if self._realtime:
            self._runner = RealtimeRunner(
                policy, temporal_ensemble_coeff=config.temporal_ensemble_coeff, initial_latency_s=config.initial_latency_s,
                margin_steps=config.margin_steps, replan_threshold=config.replan_threshold,
            )
        else:
            self._runner = LockstepRunner(policy, temporal_ensemble_coeff=config.temporal_ensemble_coeff)
        self.gate = StalenessGate(max_age_s=config.max_observation_age_s)
        self._pairer: ObservationPairer[np.ndarray, StateHalf] = ObservationPairer()
        self._episodes = EpisodeTracker()
        self._held: Pair[np.ndarray, StateHalf] | None = None  # paired before its start event
        self._sim_step_seen = False  # a sim that publishes SIM_STEP marks the terminal observation
        self._done: dict[int, bool] = {}  # stamp -> SIM_STEP's done flag (recent steps)
        self._awaiting_step: dict[int, Pair[np.ndarray, StateHalf]] = {}  # paired, SIM_STEP not yet in
        self._last_lockstep_ns = -1  # lockstep: newest stamp answered (or claimed for an answer)
        self._answered: tuple[int, np.ndarray] | None = None  # lockstep: the last action sent, by stamp
        self.repeated_answers = 0  # lockstep: re-sent observations answered again from the cache
        self.counters = {"refused_images": 0, "refused_joint_states": 0, "waiting_steps": 0, "failed_inferences": 0}
        self._last_action: np.ndarray | None = None  # the episode's last action (14,)
        self._object_seed: int | None = None
        self._object_start = np.zeros(7)

    def describe(self) -> str:
        """The chunking in words (the node's ready line)."""
        plan = self._runner.plan.config
        if plan.ensembling:
            return f"temporal ensembling m={plan.temporal_ensemble_coeff}"
        return f"n_action_steps={plan.n_action_steps}"

    def _warn(self, kind: str, text: str, level: str = "warning") -> None:
        if self._throttle.allows(kind):
            self._log(level, text)  # type: ignore[arg-type]

    # -- inputs -----------------------------------------------------------------------------

    def clock(self, stamp_ns: int) -> None:
        self.gate.observe_clock(stamp_ns)

    def episode_event(self, values: Mapping[str, str], stamp_ns: int) -> None:
        change = self._episodes.follow(values, stamp_ns, self._log)
        episode = self._episodes.episode
        if change == "started" and episode is not None:
            self._runner.reset(seed=episode.seed)
            self._last_action = None
            self._answered = None
            self._log("info", f"episode {episode.episode_id} (seed {episode.seed}) started: queue reset")
            held, self._held = self._held, None
            if held is not None and held.stamp_ns >= episode.start_ns:
                self._act(held)

    def refused(self, kind: str, stamp_ns: int, problem: str) -> None:
        """An input (``image`` or ``joint_state``) the node could not convert."""
        counter = f"refused_{kind}s"
        self.counters[counter] += 1
        self._warn(counter, f"refused {kind.replace('_', ' ')} at stamp {stamp_ns} ns: {problem} "
                            f"({self.counters[counter]} refused)")

    def image(self, stamp_ns: int, pixels: np.ndarray) -> None:
        """A camera frame ``(H, W, 3)`` uint8 the stage may keep."""
        self._on_half(self._pairer.add_image(stamp_ns, pixels))

    def joint_state(self, stamp_ns: int, qpos: np.ndarray, qvel: np.ndarray) -> None:
        state = StateHalf(qpos, qvel)
        if self._answered is not None and stamp_ns == self._answered[0]:
            # The sim re-sends an observation while it waits: the action may have been lost on
            # the way (sent before the noise node's subscription matched), so it goes again.
            self.repeated_answers += 1
            self._outputs.action(stamp_ns, self._answered[1])
            return
        if self._realtime:
            self._on_half(self._pairer.add_state(stamp_ns, state))
            self._act_realtime(stamp_ns)
        elif self._is_planned(stamp_ns):
            if stamp_ns > self._last_lockstep_ns:  # a re-sent observation is answered once
                self._last_lockstep_ns = stamp_ns
                self._on_half(Pair(stamp_ns, None, state))  # type: ignore[arg-type]  # no frame needed
        else:
            self._on_half(self._pairer.add_state(stamp_ns, state))

    def sim_step(self, values: Mapping[str, str], stamp_ns: int) -> None:
        try:
            sim_step = SimStep.parse(values)
        except PayloadError as error:
            self._warn("sim_step", f"ignoring a malformed sim step: {error}")
            return
        done = sim_step.done
        self._sim_step_seen = True
        self._done[stamp_ns] = done
        if not sim_step.image and not done and not self._realtime:
            self._check_frame_not_needed(stamp_ns)
        while len(self._done) > 64:
            del self._done[min(self._done)]
        pair = self._awaiting_step.pop(stamp_ns, None)
        if pair is not None and not done:
            self._dispatch(pair)

    def close(self) -> None:
        """Stop the inference worker (real-time mode)."""
        self._runner.close()

    # -- protocol ---------------------------------------------------------------------------

    def _episode_step(self, stamp_ns: int) -> int | None:
        episode = self._episodes.episode
        return episode.step_of(stamp_ns) if episode is not None and episode.covers(stamp_ns) else None

    def _is_planned(self, stamp_ns: int) -> bool:
        """Lockstep: whether the action of ``stamp_ns`` is already planned (no new chunk, hence no
        camera frame, is needed for it)."""
        step = self._episode_step(stamp_ns)
        return step is not None and not self._runner.plan.needs_chunk(step)

    def _check_frame_not_needed(self, stamp_ns: int) -> None:
        step = self._episode_step(stamp_ns)
        if step is not None and self._runner.plan.needs_chunk(step):
            plan = self._runner.plan.config
            every = "every step (temporal ensembling)" if plan.ensembling else f"every {plan.n_action_steps} steps"
            self._warn("no_frame", f"step {step} needs a new chunk but the sim publishes no camera frame for it: this "
                                   f"policy replans {every}; set sim_bridge_node's image_period to 1 or to a divisor of that",
                       level="error")

    def _on_half(self, pair: Pair[np.ndarray, StateHalf] | None) -> None:
        if pair is None:
            return
        if self._sim_step_seen:
            # The sim says which observation is terminal (done): it gets no action, whichever
            # of the observation and the SIM_STEP message arrives first.
            done = self._done.get(pair.stamp_ns)
            if done is None:
                self._awaiting_step[pair.stamp_ns] = pair
                while len(self._awaiting_step) > 8:
                    del self._awaiting_step[min(self._awaiting_step)]
                return
            if done:
                return
        self._dispatch(pair)

    def _dispatch(self, pair: Pair[np.ndarray, StateHalf]) -> None:
        episode = self._episodes.episode
        if episode is None or not episode.covers(pair.stamp_ns):
            self._held = pair  # answered if the next start event says it belongs to that episode
            return
        self._act(pair)

    def _act(self, pair: Pair[np.ndarray, StateHalf]) -> None:
        """A complete observation of the episode: lockstep answers it; realtime offers it."""
        episode = self._episodes.episode
        assert episode is not None  # callers check
        step = episode.step_of(pair.stamp_ns)
        if isinstance(self._runner, RealtimeRunner):
            runner = self._runner
            if self.gate.age_s(pair.stamp_ns) <= self.gate.max_age_s:  # an old frame starts no chunk
                self._run(lambda: runner.offer(self._observation(pair, step, episode), step), step, episode)
            return
        lockstep = self._runner
        self._last_lockstep_ns = max(self._last_lockstep_ns, pair.stamp_ns)
        self._answer(pair.stamp_ns, step, episode, lambda: lockstep.step(self._observation(pair, step, episode), step))

    def _act_realtime(self, stamp_ns: int) -> None:
        """Realtime: every joint state of the episode gets the planned action of its step, also one
        handled after the episode's end event (the end comes on another topic, and the executor
        may serve it first: the last step's record was then missing and the bag incomplete, seen
        in ``acorn bench realtime`` under load). The terminal observation (the end's stamp) gets none."""
        episode = self._episodes.episode
        if (episode is None or not episode.holds(stamp_ns) or stamp_ns == episode.end_ns
                or self._done.get(stamp_ns)):
            return
        step = episode.step_of(stamp_ns)
        assert isinstance(self._runner, RealtimeRunner)
        runner = self._runner
        self._answer(stamp_ns, step, episode, lambda: runner.act(step))

    def _answer(self, stamp_ns: int, step: int, episode: Episode, compute: Callable[[], StepResult]) -> None:
        accepted, age_s = self.gate.accept(stamp_ns)
        if not accepted:
            self._warn("stale", f"not acting on the observation of step {step}: it is {age_s * 1e3:.0f} ms old "
                                f"(max_observation_age {self.gate.max_age_s * 1e3:.0f} ms; {self.gate.stale_count} stale so far)")
            if isinstance(self._runner, RealtimeRunner):
                # The sim executes its plan whatever this observation's age: the step's record
                # holds the planned action (or the held last one), as for a step no plan covers;
                # without it a late observation made the whole episode's bag incomplete.
                planned = self._run(lambda: self._runner.act(step), step, episode)  # type: ignore[union-attr]
                action = planned.action if planned is not None and planned.action is not None else self._last_action
                if action is not None:
                    self._outputs.action(stamp_ns, action)
            self._status(stamp_ns, episode, step, StepResult(None), age_s)
            return
        result = self._run(compute, step, episode)
        if result is None:
            return
        action = result.action
        if action is None:
            self.counters["waiting_steps"] += 1
            # Real time: on a step no plan covers the sim holds its last command (and counts the
            # step missed); the record of the step holds the last action likewise.
            action = self._last_action if self._realtime else None
        else:
            self._last_action = action
        if action is not None:
            self._outputs.action(stamp_ns, action)
            if not self._realtime:
                self._answered = (stamp_ns, action)
        self._status(stamp_ns, episode, step, result, age_s)

    def _run(self, compute: Callable[[], Any], step: int, episode: Episode) -> Any:
        """``compute()`` with inference failures logged, not raised; new chunks go out.

        Raises:
            InferenceError: the policy's output cannot be acted on (a non-finite chunk). Every
                later step would fail alike while the sim waits for an answer, so the run stops
                here (the node exits with the error) instead of stalling.
        """
        try:
            result = compute()
        except Exception as error:  # noqa: BLE001 - a failing policy is reported, not a crash
            self.counters["failed_inferences"] += 1
            fatal = _inference_error(error)
            if fatal is not None:
                raise InferenceError(f"policy inference failed at step {step} of episode {episode.episode_id}: "
                                     f"{fatal}") from fatal
            self._warn("failed", f"policy inference failed at step {step}: {error!r} "
                                 f"({self.counters['failed_inferences']} failures)", level="error")
            return None
        for chunk in result.chunks if isinstance(result, StepResult) else result:
            self._chunk(chunk, episode)
        return result

    def _observation(self, pair: Pair[np.ndarray, StateHalf], step: int, episode: Episode) -> Any:
        from acorn.sim import Observation

        return Observation(
            qpos=pair.state.qpos, qvel=pair.state.qvel, image=pair.image,
            ee_positions=np.full((2, 3), np.nan),  # not an input of any policy here
            step=step,
            object_pose=self._object_pose(episode.seed),  # the start poses: the privileged expert plans from them
        )

    def _object_pose(self, seed: int) -> np.ndarray:
        """The episode's object start poses, drawn once per seed (a RandomState per step cost the
        policy node ~0.3 ms a step in a profile)."""
        if self._object_seed != seed:
            from acorn.sim.tasks import sample_object_pose

            self._object_seed, self._object_start = seed, sample_object_pose(self.config.task, seed)
        return self._object_start.copy()  # the observation's own, as a fresh draw was

    def _chunk(self, chunk: Chunk, episode: Episode) -> None:
        stamp_ns = episode.start_ns + chunk.anchor_step * DT_NS  # the observation it came from
        self._outputs.chunk(stamp_ns, chunk.actions)
        if not self._realtime:
            return
        steps = range(chunk.anchor_step, chunk.anchor_step + len(chunk.actions))
        found = [self._runner.plan.action_for(step) for step in steps]
        planned = [action for action in found if action is not None]
        if len(planned) < len(found):  # a chunk the plan did not take (an older anchor)
            return
        self._outputs.trajectory(stamp_ns, np.stack(planned))  # (k, 14)

    def _status(self, stamp_ns: int, episode: Episode, step: int, result: StepResult, age_s: float) -> None:
        latency = result.inference_latency_s
        self._outputs.status(stamp_ns, PolicyStatus(
            inference_latency_ms=latency * 1e3 if not math.isnan(latency) else math.nan,
            observation_age_ms=age_s * 1e3, queue_depth=result.queue_depth, stale_observations=self.gate.stale_count,
            episode_id=episode.episode_id, step=step, extra=dict(self.counters),
        ))
