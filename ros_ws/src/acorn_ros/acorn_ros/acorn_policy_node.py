"""acorn_policy_node: a policy (ACT checkpoint, ours or LeRobot's, or the scripted expert) on ROS 2.

Subscribes to the camera image and the joint state, pairs them by their shared sim-time stamp
(:class:`acorn.deploy.ObservationPairer`) and answers each paired observation with one 14-D
action on POLICY_ACTION (sensor_msgs/JointState, stamped with the observation's stamp). Each
computed chunk also goes to POLICY_CHUNK (trajectory_msgs/JointTrajectory: the chunk's anchor
observation stamp, row i at time_from_start = i * DT), and every answered step to POLICY_STATUS
(``acorn.payloads.PolicyStatus``: latency, observation age, queue depth, stale observations,
episode_id, step, and the counters refused_images, refused_joint_states, waiting_steps).

Modes (parameter ``mode``):

- ``lockstep``: chunks are computed synchronously when the plan needs one (every
  ``n_action_steps``, or every step with temporal ensembling): the run is deterministic. A step
  whose action is already planned is answered from its joint state alone, without waiting for
  (or needing) its camera frame, so the sim may render only the frames a new chunk is computed
  from (its ``image_period``); a step that needs a chunk but for which the sim says no frame
  comes (SIM_STEP ``image`` false) is logged as an error naming the fix.
- ``realtime``: chunks are computed ahead in a worker thread (:class:`acorn.deploy.RealtimeRunner`)
  from the newest paired observation, so the callback never waits for an inference. Every joint
  state of the episode is answered with its step's planned action, also when its best-effort
  camera frame was lost (the frame only matters for the next chunk). Observations older than
  ``max_observation_age`` (sim clock) are not acted on, warned about and counted. Until the
  episode's first chunk lands no action is published (the sim holds its position); a later
  step no plan covers (a chunk landed late: the sim holds and counts the step missed) gets the
  last action again, counted in ``waiting_steps``, so the episode's record stays whole.

Episodes: the queue is reset and the policy re-seeded on each EPISODE_EVENTS ``start`` (the
scripted expert plans from the episode seed). Observations are only acted on inside an episode
whose start stamp they do not precede; one that pairs before its start event arrives is held
and answered when the event comes. When the sim publishes SIM_STEP (sim_bridge_node does), an
observation is answered only once its SIM_STEP is in, and the terminal one (``done``) is not
answered at all, so the action stream is the same whatever the arrival order.

Inputs that cannot be used (image not rgb8 or of the wrong size, joint state of the wrong
length or joint names) are refused with one log line naming the problem, never a traceback.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, JointState
from trajectory_msgs.msg import JointTrajectory

from acorn import topics
from acorn.deploy.episodes import Episode, EpisodeEventError, EpisodeTracker
from acorn.deploy.modes import MODES
from acorn.deploy.pairing import ObservationPairer, Pair
from acorn.deploy.runner import Chunk, LockstepRunner, RealtimeRunner, StepResult
from acorn.deploy.staleness import StalenessGate
from acorn.payloads import PayloadError, PolicyStatus, SimStep
from acorn.sim.constants import JOINT_NAMES, sample_cube_pose
from acorn.task import IMAGE_HEIGHT, IMAGE_WIDTH
from acorn_ros.messages import (
    DT_NS,
    image_array,
    image_problem,
    joint_names_mismatch,
    joint_state_message,
    key_values_message,
    ns_from_time,
    read_key_values,
    trajectory_message,
)
from acorn_ros.qos import CLOCK_QOS, EVENT_SUBSCRIBER_QOS, IMAGE_QOS, STATE_QOS
from acorn_ros.runtime import READY_MESSAGE, ParameterSpec, declare_parameters, in_range, one_of, run_node

NODE_NAME = "acorn_policy_node"
#: The runtimes build their input tensors on the CPU; no other device is offered until they move themselves.
DEVICES = ("cpu",)
#: How often a repeated warning (refused input, stale observation) may be logged [s].
WARN_THROTTLE_S = 2.0


def _topic_name(value: object) -> str | None:
    if not isinstance(value, str) or not value.strip("/") or " " in value or "//" in value:
        return f"{value!r} is not a topic name (absolute, or relative to the node's namespace)"
    return None


def _policy_spec(value: object) -> str | None:
    if not isinstance(value, str) or not value.strip():
        return "give a checkpoint folder (ours or LeRobot's) or 'expert'"
    return None


PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("policy", "expert", "checkpoint folder (ours or LeRobot's) or 'expert'", _policy_spec),
    ParameterSpec("mode", "lockstep", "lockstep (synchronous, deterministic) or realtime (worker thread)", one_of(*MODES)),
    ParameterSpec(
        "image_topic", topics.relative(topics.CAMERA_IMAGE), "camera image topic (sensor_msgs/Image, rgb8)", _topic_name
    ),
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
    ParameterSpec("device", "cpu", "torch device of the model (cpu only: the runtimes build CPU tensors)", one_of(*DEVICES)),
    ParameterSpec(
        "initial_latency", 0.2,
        "realtime: inference latency assumed before the first measurement [s] (sets how early the next chunk is asked for)",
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
    ParameterSpec(
        "torch_threads", 0, "torch intra-op threads (0: torch's default, one per core)", in_range(0, 256, integer=True)
    ),
    ParameterSpec(
        "warmup", True,
        "run one inference on a blank observation at start-up (the first torch call is ~10x slower) and use its "
        "latency as the realtime initial estimate",
    ),
)


@dataclass(frozen=True)
class _StateHalf:
    qpos: np.ndarray  # (14,)
    qvel: np.ndarray  # (14,)


def load_deployable_policy(spec: str) -> object:
    """``acorn.policy.load_policy(spec)``: a checkpoint's runtime or the expert, on the CPU."""
    from acorn.policy.checkpoint import load_policy

    return load_policy(spec)


class AcornPolicyNode(Node):
    """See the module docstring."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME, namespace=topics.NAMESPACE)
        declare_parameters(self, PARAMETERS)
        value = lambda name: self.get_parameter(name).value  # noqa: E731
        self._mode: str = value("mode")
        self._height: int = value("image_height")
        self._width: int = value("image_width")
        coeff = float(value("temporal_ensemble_coeff"))
        ensemble = coeff if coeff >= 0.0 else None

        self._policy_spec: str = value("policy")
        if value("torch_threads") and self._policy_spec != "expert":
            import torch

            torch.set_num_threads(int(value("torch_threads")))
        started = time.perf_counter()
        self._policy = load_deployable_policy(self._policy_spec)
        load_s = time.perf_counter() - started
        initial_latency = float(value("initial_latency"))
        warmup_s = self._warm_up() if value("warmup") else None
        if warmup_s is not None:
            initial_latency = warmup_s
        if self._mode == "lockstep":
            self._runner: LockstepRunner | RealtimeRunner = LockstepRunner(self._policy, temporal_ensemble_coeff=ensemble)
        else:
            self._runner = RealtimeRunner(
                self._policy,
                temporal_ensemble_coeff=ensemble,
                initial_latency_s=initial_latency,
                margin_steps=int(value("margin_steps")),
                replan_threshold=None if value("replan_threshold") < 0 else int(value("replan_threshold")),
            )
        self._gate = StalenessGate(max_age_s=float(value("max_observation_age")))
        self._pairer: ObservationPairer[np.ndarray, _StateHalf] = ObservationPairer()
        self._episodes = EpisodeTracker()
        self._held: Pair[np.ndarray, _StateHalf] | None = None  # paired before its start event
        self._sim_step_seen = False  # a sim that publishes SIM_STEP marks the terminal observation
        self._done: dict[int, bool] = {}  # stamp -> SIM_STEP's done flag (recent steps)
        self._awaiting_step: dict[int, Pair[np.ndarray, _StateHalf]] = {}  # paired, SIM_STEP not yet in
        self._last_lockstep_ns = -1  # lockstep: newest stamp answered (or claimed for an answer)
        self._counters = {"refused_images": 0, "refused_joint_states": 0, "waiting_steps": 0, "failed_inferences": 0}
        self._last_action: np.ndarray | None = None  # the episode's last published action (14,)

        self._action_pub = self.create_publisher(JointState, topics.relative(topics.POLICY_ACTION), STATE_QOS)
        self._chunk_pub = self.create_publisher(JointTrajectory, topics.relative(topics.POLICY_CHUNK), STATE_QOS)
        self._trajectory_pub = self.create_publisher(JointTrajectory, topics.relative(topics.POLICY_TRAJECTORY), STATE_QOS)
        self._status_pub = self.create_publisher(DiagnosticArray, topics.relative(topics.POLICY_STATUS), STATE_QOS)
        # The episode subscription is created first: when an event and an observation are
        # ready in the same wait, rclpy's executor serves the event first.
        self.create_subscription(DiagnosticArray, topics.relative(topics.EPISODE_EVENTS), self._on_episode, EVENT_SUBSCRIBER_QOS)
        self.create_subscription(Clock, topics.relative(topics.CLOCK), self._on_clock, CLOCK_QOS)
        self.create_subscription(DiagnosticArray, topics.relative(topics.SIM_STEP), self._on_sim_step, STATE_QOS)
        self.create_subscription(JointState, value("joint_state_topic"), self._on_joint_state, STATE_QOS)
        self.create_subscription(Image, value("image_topic"), self._on_image, IMAGE_QOS)
        plan = self._runner.plan.config
        chunking = (
            f"temporal ensembling m={plan.temporal_ensemble_coeff}"
            if plan.ensembling
            else f"n_action_steps={plan.n_action_steps}"
        )
        warm = f", warm-up inference {warmup_s * 1e3:.0f} ms" if warmup_s is not None else ""
        self.get_logger().info(
            f"{READY_MESSAGE}: policy={self._policy_spec} ({type(self._policy).__name__}, loaded in {load_s:.2f} s{warm}) "
            f"mode={self._mode} {chunking} image={self._height}x{self._width} "
            f"max_observation_age={self._gate.max_age_s} s"
        )

    def _warm_up(self) -> float | None:
        """One chunk prediction on a blank observation (chunking policies only); its latency [s].

        The first forward pass of a torch model allocates and initialises kernels and takes
        several times a normal one; doing it here keeps it out of the first episode.
        """
        from acorn.sim import Observation

        if not hasattr(getattr(self._policy, "config", None), "n_action_steps"):
            return None  # the expert plans per episode; nothing to warm
        blank = Observation(
            qpos=np.zeros(len(JOINT_NAMES)), qvel=np.zeros(len(JOINT_NAMES)),
            image=np.zeros((self._height, self._width, 3), np.uint8), ee_positions=np.zeros((2, 3)),
            step=0, cube_pose=np.zeros(7),
        )
        self._policy.predict_action_chunk(blank)  # type: ignore[attr-defined]  # the slow first call
        started = time.perf_counter()
        self._policy.predict_action_chunk(blank)  # type: ignore[attr-defined]
        return time.perf_counter() - started

    # -- inputs -----------------------------------------------------------------------------

    def _on_clock(self, message: Clock) -> None:
        self._gate.observe_clock(ns_from_time(message.clock))

    @property
    def _episode(self) -> Episode | None:
        return self._episodes.episode

    def _on_episode(self, message: DiagnosticArray) -> None:
        try:
            change = self._episodes.apply(read_key_values(message), ns_from_time(message.header.stamp))
        except EpisodeEventError as error:
            self.get_logger().warning(f"ignoring {error}")
            return
        episode = self._episodes.episode
        if change == "started" and episode is not None:
            self._runner.reset(seed=episode.seed)
            self._last_action = None
            self.get_logger().info(f"episode {episode.episode_id} (seed {episode.seed}) started: queue reset")
            held, self._held = self._held, None
            if held is not None and held.stamp_ns >= episode.start_ns:
                self._act(held)

    def _on_image(self, message: Image) -> None:
        problem = image_problem(message, height=self._height, width=self._width)
        if problem is not None:
            self._counters["refused_images"] += 1
            self.get_logger().warning(
                f"refused image at stamp {ns_from_time(message.header.stamp)} ns: {problem} "
                f"({self._counters['refused_images']} refused)",
                throttle_duration_sec=WARN_THROTTLE_S,
            )
            return
        pixels = image_array(message).copy()  # (H, W, 3); the message buffer is not ours to keep
        self._on_half(self._pairer.add_image(ns_from_time(message.header.stamp), pixels))

    def _on_joint_state(self, message: JointState) -> None:
        problem = joint_names_mismatch(message, JOINT_NAMES)
        if problem is None and len(message.position) != len(JOINT_NAMES):
            problem = f"joint state has {len(message.position)} positions, expected {len(JOINT_NAMES)}"
        if problem is None and len(message.velocity) not in (0, len(JOINT_NAMES)):
            problem = f"joint state has {len(message.velocity)} velocities, expected {len(JOINT_NAMES)} or none"
        if problem is not None:
            self._counters["refused_joint_states"] += 1
            self.get_logger().warning(
                f"refused joint state at stamp {ns_from_time(message.header.stamp)} ns: {problem} "
                f"({self._counters['refused_joint_states']} refused)",
                throttle_duration_sec=WARN_THROTTLE_S,
            )
            return
        qpos = np.array(message.position, dtype=np.float64)  # (14,)
        qvel = np.array(message.velocity, dtype=np.float64) if len(message.velocity) else np.zeros(len(JOINT_NAMES))
        stamp = ns_from_time(message.header.stamp)
        state = _StateHalf(qpos, qvel)
        if self._mode == "realtime":
            self._on_half(self._pairer.add_state(stamp, state))
            self._act_realtime(stamp)
        elif self._is_planned(stamp):
            if stamp > self._last_lockstep_ns:  # a re-sent observation is answered once
                self._last_lockstep_ns = stamp
                self._on_half(Pair(stamp, None, state))  # type: ignore[arg-type]  # no frame needed
        else:
            self._on_half(self._pairer.add_state(stamp, state))

    def _episode_step(self, stamp_ns: int) -> int | None:
        """The step of ``stamp_ns`` in the running episode, or None when no episode covers it."""
        episode = self._episode
        return episode.step_of(stamp_ns) if episode is not None and episode.covers(stamp_ns) else None

    def _is_planned(self, stamp_ns: int) -> bool:
        """Lockstep: whether the action of ``stamp_ns`` is already planned (no new chunk, hence no
        camera frame, is needed for it)."""
        step = self._episode_step(stamp_ns)
        return step is not None and not self._runner.plan.needs_chunk(step)

    def _on_sim_step(self, message: DiagnosticArray) -> None:
        try:
            sim_step = SimStep.parse(read_key_values(message))
        except PayloadError as error:
            self.get_logger().warning(f"ignoring a malformed sim step: {error}", throttle_duration_sec=WARN_THROTTLE_S)
            return
        stamp = ns_from_time(message.header.stamp)
        done = sim_step.done
        self._sim_step_seen = True
        self._done[stamp] = done
        if not sim_step.image and not done and self._mode == "lockstep":
            self._check_frame_not_needed(stamp)
        while len(self._done) > 64:
            del self._done[min(self._done)]
        pair = self._awaiting_step.pop(stamp, None)
        if pair is not None and not done:
            self._dispatch(pair)

    def _check_frame_not_needed(self, stamp_ns: int) -> None:
        """The sim publishes no frame for ``stamp_ns``: an error if a new chunk is due there."""
        step = self._episode_step(stamp_ns)
        if step is not None and self._runner.plan.needs_chunk(step):
            plan = self._runner.plan.config
            every = "every step (temporal ensembling)" if plan.ensembling else f"every {plan.n_action_steps} steps"
            self.get_logger().error(
                f"step {step} needs a new chunk but the sim publishes no camera frame for it: this policy "
                f"replans {every}; set sim_bridge_node's image_period to 1 or to a divisor of that",
                throttle_duration_sec=WARN_THROTTLE_S,
            )

    def _on_half(self, pair: Pair[np.ndarray, _StateHalf] | None) -> None:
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

    def _dispatch(self, pair: Pair[np.ndarray, _StateHalf]) -> None:
        episode = self._episode
        if episode is None or not episode.covers(pair.stamp_ns):
            self._held = pair  # answered if the next start event says it belongs to that episode
            return
        self._act(pair)

    # -- acting -----------------------------------------------------------------------------

    def _act(self, pair: Pair[np.ndarray, _StateHalf]) -> None:
        """A complete observation of the episode: lockstep answers it; realtime offers it."""
        episode = self._episode
        assert episode is not None  # callers check
        step = episode.step_of(pair.stamp_ns)
        if self._mode == "realtime":
            if self._gate.age_s(pair.stamp_ns) <= self._gate.max_age_s:  # an old frame starts no chunk
                self._run(lambda: self._runner.offer(self._observation(pair, step, episode), step), step, episode)  # type: ignore[union-attr]
            return
        self._last_lockstep_ns = max(self._last_lockstep_ns, pair.stamp_ns)
        self._answer(pair.stamp_ns, step, episode, lambda: self._runner.step(self._observation(pair, step, episode), step))

    def _act_realtime(self, stamp_ns: int) -> None:
        """Realtime: every joint state of the episode gets the planned action of its step, with or
        without its camera frame (a lost best-effort frame costs no action)."""
        episode = self._episode
        if episode is None or not episode.covers(stamp_ns) or self._done.get(stamp_ns):
            return
        step = episode.step_of(stamp_ns)
        self._answer(stamp_ns, step, episode, lambda: self._runner.act(step))  # type: ignore[union-attr]

    def _answer(self, stamp_ns: int, step: int, episode: Episode, compute: Callable[[], StepResult]) -> None:
        accepted, age_s = self._gate.accept(stamp_ns)
        if not accepted:
            self.get_logger().warning(
                f"not acting on the observation of step {step}: it is {age_s * 1e3:.0f} ms old "
                f"(max_observation_age {self._gate.max_age_s * 1e3:.0f} ms; {self._gate.stale_count} stale so far)",
                throttle_duration_sec=WARN_THROTTLE_S,
            )
            self._publish_status(stamp_ns, episode, step, StepResult(None), age_s)
            return
        result = self._run(compute, step, episode)
        if result is None:
            return
        action = result.action
        if action is None:
            self._counters["waiting_steps"] += 1
            # Real time: on a step no plan covers the sim holds its last command (and counts the
            # step missed); the record of the step holds the last action likewise.
            action = self._last_action if self._mode == "realtime" else None
        else:
            self._last_action = action
        if action is not None:
            self._action_pub.publish(joint_state_message(JOINT_NAMES, action, stamp_ns))
        self._publish_status(stamp_ns, episode, step, result, age_s)

    def _run(self, compute: Callable[[], Any], step: int, episode: Episode) -> Any:
        """``compute()`` with inference failures logged, not raised; new chunks are published."""
        try:
            result = compute()
        except Exception as error:  # noqa: BLE001 - a failing policy is reported, not a crash
            self._counters["failed_inferences"] += 1
            self.get_logger().error(
                f"policy inference failed at step {step}: {error!r} ({self._counters['failed_inferences']} failures)",
                throttle_duration_sec=WARN_THROTTLE_S,
            )
            return None
        chunks = result.chunks if isinstance(result, StepResult) else result
        for chunk in chunks:
            self._publish_chunk(chunk, episode)
        return result

    def _observation(self, pair: Pair[np.ndarray, _StateHalf], step: int, episode: Episode) -> Any:
        from acorn.sim import Observation

        return Observation(
            qpos=pair.state.qpos,
            qvel=pair.state.qvel,
            image=pair.image,
            ee_positions=np.full((2, 3), np.nan),  # not an input of any policy here
            step=step,
            cube_pose=sample_cube_pose(episode.seed),  # the start pose: the privileged expert plans from it
        )

    def _publish_chunk(self, chunk: Chunk, episode: Episode) -> None:
        """The raw chunk on POLICY_CHUNK; in real time also the plan it makes (POLICY_TRAJECTORY:
        from its anchor to its end, ensembled with the older chunks when ensembling)."""
        stamp_ns = episode.start_ns + chunk.anchor_step * DT_NS  # the observation it came from
        self._chunk_pub.publish(trajectory_message(JOINT_NAMES, chunk.actions, stamp_ns))
        if self._mode != "realtime":
            return
        steps = range(chunk.anchor_step, chunk.anchor_step + len(chunk.actions))
        found = [self._runner.plan.action_for(step) for step in steps]
        planned = [action for action in found if action is not None]
        if len(planned) < len(found):  # a chunk the plan did not take (an older anchor)
            return
        self._trajectory_pub.publish(trajectory_message(JOINT_NAMES, np.stack(planned), stamp_ns))  # (k, 14)

    def _publish_status(self, stamp_ns: int, episode: Episode, step: int, result: StepResult, age_s: float) -> None:
        latency = result.inference_latency_s
        values = PolicyStatus(
            inference_latency_ms=latency * 1e3 if not math.isnan(latency) else math.nan,
            observation_age_ms=age_s * 1e3, queue_depth=result.queue_depth, stale_observations=self._gate.stale_count,
            episode_id=episode.episode_id, step=step, extra=dict(self._counters),
        ).values()
        self._status_pub.publish(key_values_message(NODE_NAME, values, stamp_ns, message=self._policy_spec))

    def close(self) -> None:
        """Stop the inference worker (real-time mode)."""
        self._runner.close()


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``acorn_policy_node`` (``ros2 run acorn_ros acorn_policy_node``)."""
    return run_node(AcornPolicyNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
