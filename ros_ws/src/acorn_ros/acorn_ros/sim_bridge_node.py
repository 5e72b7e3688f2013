"""sim_bridge_node: the MuJoCo ALOHA transfer-cube sim (``acorn.sim``) on ROS 2 topics.

Per control step it publishes, all with the same sim-time stamp t = n * DT (n counts the
observations this node has published since it started, from 1, monotonic across episodes):
``/clock``, SIM_STEP (episode id, step, reward of the transition into this observation, success,
done, image: whether a camera frame goes with it), EE_POSES, JOINT_STATES and CAMERA_IMAGE (see
``acorn.topics``). CAMERA_IMAGE carries a frame on the episode steps that are multiples of
``image_period`` (default 1: every step; the lockstep launcher sets it to a chunking policy's
``n_action_steps``, the only steps whose frame such a policy looks at). Episode start/end go to
EPISODE_EVENTS (reliable, transient local: a late joiner gets the last event).

Commands (COMMAND, sensor_msgs/JointState with 14 positions, stamp = the observation answered):

- ``lockstep``: the sim advances exactly one step per command stamped with the current
  observation's stamp; other stamps are counted as stale and ignored. While waiting, the
  current observation is re-sent every ``resend_period`` seconds, so a late subscriber or a
  lost best-effort image never deadlocks the loop.
- ``realtime``: the sim executes streamed plans on its own 50 Hz wall-clock timer
  (:class:`acorn.deploy.trajectory.TrajectoryExecutor`): COMMAND_TRAJECTORY
  (trajectory_msgs/JointTrajectory, stamp = the observation it was computed from, point k at
  ``time_from_start = k * DT`` for step anchor + k). At step n it runs the point for n of the
  newest trajectory that covers n; a step none covers is missed (the last command is held and
  counted). A trajectory is accepted or refused whole (no points, more than
  ``max_trajectory_points``, unknown or missing joint names, NaN/Inf, outside the joint limits,
  duplicate, out-of-order or stale stamps): refusals are logged with the reason and counted, the
  last valid plan keeps running. The executed command of each step is published on COMMAND
  (stamped with the observation it is applied to), each change of the executing plan on
  CHUNK_SWITCH (step, anchor step, jump between the old and the new plan, observation age).
  The node runs under SCHED_FIFO ``realtime_priority`` (a robot controller's priority; it warns
  and runs normally where that is not permitted), so its tick preempts the other nodes.
  The episode's clock starts with its first accepted plan (a robot waits at its start pose
  for its first trajectory): until then the reset observation is re-sent every
  ``resend_period`` s, as in lockstep, and no step is taken or missed. The render runs only on
  the steps of ``image_period`` (camera rate 50 / 25 / 10 Hz for 1 / 2 / 5), each frame stamped
  with its step's sim time.

A refused command (wrong length or names, NaN/Inf, outside the joint limits) is logged with its
reason and counted; the last valid command is executed instead (lockstep: the step still
happens, so the loop cannot stall). HALT (std_msgs/String) holds the position and ends the
episode as failed with the reason. The reset service (std_srvs/Trigger) starts an episode
with the current value of the ``seed`` parameter and then increments it, so N resets after
``seed = S`` use seeds S..S+N-1 (``ros2 param set`` picks the next seed).
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from acorn import topics
from acorn.deploy.modes import MODES
from acorn.deploy.scheduling import DEFAULT_PRIORITY, current_priority, use_realtime_priority
from acorn.deploy.trajectory import TrajectoryExecutor, TrajectoryRefused
from acorn.payloads import ChunkSwitchMessage, EpisodeEvent, SimStep, reset_reply
from acorn.sim import JOINT_NAMES, Observation, SimConfig, TransferCubeSim, validate_command
from acorn.sim.config import RENDER_QUALITIES
from acorn.task import EPISODE_STEPS, IMAGE_HEIGHT, IMAGE_WIDTH
from acorn_ros.messages import (
    image_message,
    joint_names_mismatch,
    joint_positions,
    joint_state_message,
    key_values_message,
    ns_from_time,
    pose_array_message,
    stamp_ns_of_tick,
    time_from_ns,
    trajectory_contents,
)
from acorn_ros.qos import CLOCK_QOS, EVENT_QOS, IMAGE_QOS, STATE_QOS
from acorn_ros.runtime import READY_MESSAGE, ParameterSpec, declare_parameters, in_range, one_of, run_node

NODE_NAME = "sim_bridge_node"

PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("mode", "lockstep", "lockstep (one step per command) or realtime (50 Hz wall clock)", one_of(*MODES)),
    ParameterSpec(
        "seed", 0, "seed of the next episode; each reset uses it, then increments it",
        in_range(0, 2**31 - 1, integer=True), read_only=False,
    ),
    ParameterSpec("image_height", IMAGE_HEIGHT, "camera frame height [px]", in_range(1, 4096, integer=True)),
    ParameterSpec("image_width", IMAGE_WIDTH, "camera frame width [px]", in_range(1, 4096, integer=True)),
    ParameterSpec("render_quality", "fast", "fast (no shadows/reflections) or original", one_of(*RENDER_QUALITIES)),
    ParameterSpec("publish_images", True, "render and publish camera images"),
    ParameterSpec(
        "image_period", 1, "publish a camera frame on episode steps that are multiples of this (1: every step)",
        in_range(1, 10**6, integer=True),
    ),
    ParameterSpec("max_steps", EPISODE_STEPS, "control steps after which an episode ends", in_range(1, 10**7, integer=True)),
    ParameterSpec("end_on_success", True, "end an episode at the first step with reward 4"),
    ParameterSpec(
        "resend_period", 0.25, "lockstep: re-send the current observation after this many idle seconds",
        in_range(0.01, 60.0),
    ),
    ParameterSpec("control_rate", 50.0, "realtime: control steps per wall-clock second [Hz]", in_range(1.0, 1000.0)),
    ParameterSpec(
        "realtime_priority", DEFAULT_PRIORITY,
        "realtime: run the node under SCHED_FIFO at this priority, as a robot's controller runs (0: normal "
        "scheduling); without the permission it warns and runs normally",
        in_range(0, 99, integer=True),
    ),
    ParameterSpec(
        "max_trajectory_points", 1000, "realtime: a trajectory with more points than this is refused",
        in_range(1, 10**6, integer=True),
    ),
    ParameterSpec("frame_id", "world", "frame of the end-effector poses"),
    ParameterSpec("camera_frame_id", "top", "frame of the camera images"),
)


def _percentile_ms(periods_s: Sequence[float], q: float) -> float:
    return float(np.percentile(np.asarray(periods_s) * 1e3, q)) if periods_s else 0.0


class SimBridgeNode(Node):
    """The sim behind topics: see the module docstring for the protocol."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME, namespace=topics.NAMESPACE)
        declare_parameters(self, PARAMETERS)
        value = lambda name: self.get_parameter(name).value  # noqa: E731
        self._mode: str = value("mode")
        self._publish_images: bool = value("publish_images")
        self._frame_id: str = value("frame_id")
        self._camera_frame_id: str = value("camera_frame_id")
        self._sim = TransferCubeSim(
            SimConfig(
                image_height=value("image_height"),
                image_width=value("image_width"),
                max_steps=value("max_steps"),
                end_on_success=value("end_on_success"),
                render_quality=value("render_quality"),
                render_images=self._publish_images,
                image_period=value("image_period"),
            )
        )  # loads the MJCF (~0.1 s); the GL context is made on the first render

        self._clock_pub = self.create_publisher(Clock, topics.relative(topics.CLOCK), CLOCK_QOS)
        self._step_pub = self.create_publisher(DiagnosticArray, topics.relative(topics.SIM_STEP), STATE_QOS)
        self._ee_pub = self.create_publisher(PoseArray, topics.relative(topics.EE_POSES), STATE_QOS)
        self._joint_pub = self.create_publisher(JointState, topics.relative(topics.JOINT_STATES), STATE_QOS)
        self._image_pub = self.create_publisher(Image, topics.relative(topics.CAMERA_IMAGE), IMAGE_QOS)
        self._event_pub = self.create_publisher(DiagnosticArray, topics.relative(topics.EPISODE_EVENTS), EVENT_QOS)
        self._plans = TrajectoryExecutor(max_points=value("max_trajectory_points"))
        if self._mode == "lockstep":
            self.create_subscription(JointState, topics.relative(topics.COMMAND), self._on_command, STATE_QOS)
        else:
            self._executed_pub = self.create_publisher(JointState, topics.relative(topics.COMMAND), STATE_QOS)
            self._switch_pub = self.create_publisher(DiagnosticArray, topics.relative(topics.CHUNK_SWITCH), STATE_QOS)
            self.create_subscription(JointTrajectory, topics.relative(topics.COMMAND_TRAJECTORY), self._on_trajectory, STATE_QOS)
        self.create_subscription(String, topics.relative(topics.HALT), self._on_halt, STATE_QOS)
        self.create_service(Trigger, topics.relative(topics.RESET_SERVICE), self._on_reset)

        # Episode state.
        self._tick = 0  # observations published so far; the next one gets tick + 1
        self._episode_id = -1
        self._episode_seed = -1
        self._running = False
        self._stamp_ns = 0  # stamp of the current observation
        self._start_stamp_ns = 0  # stamp of the current episode's reset observation
        self._held = np.zeros(len(JOINT_NAMES))  # last valid command (14,)
        self._max_reward = 0
        self._current_messages: list[tuple[object, object]] = []  # (publisher, message) to re-send
        self._last_publish = time.monotonic()
        # Wall-clock instant each command of the episode was applied [s] (before the physics step and
        # the render that follows it); real time counts from its first plan, not from the reset.
        self._step_times: list[float] = []
        self._waits: list[float] = []  # lockstep: observation published -> its command arrived [s]
        self._computes: list[float] = []  # sim step + render + publish of each step [s]
        self._counters = {"rejected_commands": 0, "stale_commands": 0, "missed_commands": 0, "resends": 0}
        self._sent: dict[str, int] = {}  # topic -> messages published in the episode (for the recorder's check)
        self._episode_start_wall = 0.0

        self._awaiting_plan = False  # realtime: the episode's clock waits for its first plan
        self.create_timer(value("resend_period") / 2.0, self._on_resend_timer)
        self._resend_period: float = value("resend_period")
        if self._mode == "realtime":
            self.create_timer(1.0 / value("control_rate"), self._on_control_timer)
            if value("realtime_priority") > 0:
                refused = use_realtime_priority(value("realtime_priority"))
                if refused:
                    self.get_logger().warning(f"the control tick runs under normal scheduling: {refused}")
        self.get_logger().info(
            f"{READY_MESSAGE}: mode={self._mode} image={value('image_height')}x{value('image_width')} "
            f"every {value('image_period')} step(s) "
            f"max_steps={value('max_steps')} next seed={value('seed')}; waiting for {topics.RESET_SERVICE}"
        )

    # -- episodes ---------------------------------------------------------------------------

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        if self._running:
            self._end_episode(success=False, reason="reset")
        seed = int(self.get_parameter("seed").value)
        observation = self._sim.reset(seed)
        self.set_parameters([Parameter("seed", Parameter.Type.INTEGER, seed + 1)])
        self._episode_id += 1
        self._episode_seed = seed
        self._running = True
        self._max_reward = 0
        self._held = observation.qpos.copy()  # holding the start pose until a command arrives
        self._counters = dict.fromkeys(self._counters, 0)
        self._sent = {}
        self._step_times = [] if self._mode == "realtime" else [time.monotonic()]
        self._waits, self._computes = [], []
        self._episode_start_wall = time.monotonic()
        self._tick += 1
        self._stamp_ns = self._start_stamp_ns = stamp_ns_of_tick(self._tick)
        self._plans.reset(start_ns=self._start_stamp_ns, hold=self._held)
        self._awaiting_plan = self._mode == "realtime"
        self._publish_event("start", reason="")
        self._publish_observation(observation, reward=0, success=False, done=False)
        response.success = True
        response.message = reset_reply(self._episode_id, seed)
        self.get_logger().info(f"episode {self._episode_id} started, seed {seed}")
        return response

    def _end_episode(self, *, success: bool, reason: str) -> None:
        self._running = False
        missed = (self._plans.counters if self._mode == "realtime" else self._counters)["missed_commands"]
        self._publish_event("end", reason=reason, success=success)
        self.get_logger().info(
            f"episode {self._episode_id} ended after {self._sim.episode_step} steps: {reason} "
            f"(max reward {self._max_reward}, {self._counters['rejected_commands']} rejected, {missed} missed commands)"
        )

    def _publish_event(self, event: str, *, reason: str, success: bool = False) -> None:
        values = EpisodeEvent(
            event=event, episode_id=self._episode_id, seed=self._episode_seed, steps=self._sim.episode_step,
            max_reward=self._max_reward, success=success, reason=reason,
        ).values()
        if event == "end":
            periods = np.diff(self._step_times).tolist() if len(self._step_times) > 1 else []
            values.update(self._counters)
            values.update({f"{topics.SENT_KEY_PREFIX}{topic}": count for topic, count in self._sent.items()})
            if self._mode == "realtime":
                values.update(self._plans.counters)  # missed_commands: steps no trajectory covered
                values.update(self._plans.switch_age_summary())
            values["wall_time_s"] = time.monotonic() - self._episode_start_wall
            values["sched_priority"] = current_priority()  # 0: normal scheduling
            values["period_p50_ms"] = _percentile_ms(periods, 50)
            values["period_p99_ms"] = _percentile_ms(periods, 99)
            values["period_max_ms"] = max(periods, default=0.0) * 1e3
            values["compute_p50_ms"] = _percentile_ms(self._computes, 50)
            values["command_wait_p50_ms"] = _percentile_ms(self._waits, 50)
        self._event_pub.publish(key_values_message("episode", values, self._stamp_ns))

    # -- stepping ---------------------------------------------------------------------------

    def _advance(self, command: np.ndarray) -> None:
        started = time.monotonic()
        self._step_times.append(started)
        result = self._sim.step(command)
        self._tick += 1
        self._stamp_ns = stamp_ns_of_tick(self._tick)
        self._max_reward = max(self._max_reward, result.reward)
        self._publish_observation(result.observation, reward=result.reward, success=result.success, done=result.done)
        self._computes.append(time.monotonic() - started)
        if result.done:
            self._end_episode(success=result.success, reason="success" if result.success else "step_limit")

    def _publish_observation(self, observation: Observation, *, reward: int, success: bool, done: bool) -> None:
        stamp = self._stamp_ns
        clock = Clock()
        clock.clock = time_from_ns(stamp)
        step_values = SimStep(
            episode_id=self._episode_id, step=observation.step, reward=reward, success=success, done=done,
            image=observation.image is not None,
        ).values()
        messages: list[tuple[object, object]] = [
            (self._clock_pub, clock),
            (self._step_pub, key_values_message("sim_step", step_values, stamp)),
            (self._ee_pub, pose_array_message(observation.ee_positions, stamp, frame_id=self._frame_id)),
            (
                self._joint_pub,
                joint_state_message(JOINT_NAMES, observation.qpos, stamp, velocities=observation.qvel),
            ),
        ]
        if observation.image is not None:
            messages.append((self._image_pub, image_message(observation.image, stamp, frame_id=self._camera_frame_id)))
        self._publish_all(messages)
        self._current_messages = messages
        self._last_publish = time.monotonic()

    def _on_resend_timer(self) -> None:
        waiting = self._mode == "lockstep" or self._awaiting_plan
        if not self._running or not waiting or time.monotonic() - self._last_publish < self._resend_period:
            return
        self._counters["resends"] += 1
        self._publish_all(self._current_messages)
        self._last_publish = time.monotonic()

    def _publish_all(self, messages: list[tuple[object, object]]) -> None:
        for publisher, message in messages:
            publisher.publish(message)  # type: ignore[attr-defined]
            topic = publisher.topic_name  # type: ignore[attr-defined]
            self._sent[topic] = self._sent.get(topic, 0) + 1

    def _on_control_timer(self) -> None:
        if not self._running or self._awaiting_plan:
            return
        step = self._sim.episode_step
        tick = self._plans.tick(step)
        self._held = tick.command
        self._executed_pub.publish(joint_state_message(JOINT_NAMES, tick.command, self._stamp_ns))
        if tick.switch is not None:
            switch = tick.switch
            values = ChunkSwitchMessage(
                episode_id=self._episode_id, step=switch.step, anchor_step=switch.anchor_step, jump=switch.jump,
                age_ms=switch.age_ms,
            ).values()
            self._switch_pub.publish(key_values_message("chunk_switch", values, self._stamp_ns))
        self._advance(tick.command)

    def _on_trajectory(self, message: JointTrajectory) -> None:
        if not self._running:
            return
        names, points, times_ns = trajectory_contents(message)
        try:
            self._plans.offer(
                ns_from_time(message.header.stamp), names, points, times_ns, current_step=self._sim.episode_step
            )
            self._awaiting_plan = False
        except TrajectoryRefused as refusal:
            self.get_logger().warning(
                f"refused trajectory ({refusal.counter.replace('_', ' ')}) at step {self._sim.episode_step}: "
                f"{refusal}; the last valid plan keeps running ({self._plans.counters[refusal.counter]} this episode)",
                throttle_duration_sec=2.0,
            )

    # -- inputs -----------------------------------------------------------------------------

    def _command_problem(self, message: JointState) -> tuple[np.ndarray | None, str | None]:
        reason = joint_names_mismatch(message, JOINT_NAMES)
        if reason is not None:
            return None, reason
        command = joint_positions(message)
        reason = validate_command(command)
        return (None, reason) if reason is not None else (command, None)

    def _on_command(self, message: JointState) -> None:
        if not self._running:
            return
        stamp = ns_from_time(message.header.stamp)
        if stamp != self._stamp_ns:
            self._counters["stale_commands"] += 1
            return
        command, reason = self._command_problem(message)
        if reason is not None:
            self._counters["rejected_commands"] += 1
            self.get_logger().warning(
                f"rejected command for step {self._sim.episode_step}: {reason}; holding the last valid "
                f"command ({self._counters['rejected_commands']} rejected this episode)"
            )
        else:
            self._held = command  # type: ignore[assignment]
        self._waits.append(time.monotonic() - self._last_publish)
        self._advance(self._held)

    def _on_halt(self, message: String) -> None:
        if not self._running:
            return
        self.get_logger().warning(f"halt requested: {message.data}")
        self._end_episode(success=False, reason=f"halted: {message.data}")

    def close(self) -> None:
        """Release the renderer's GL context before the process exits."""
        self._sim.close()


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``sim_bridge_node`` (``ros2 run acorn_ros sim_bridge_node``)."""
    return run_node(SimBridgeNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
