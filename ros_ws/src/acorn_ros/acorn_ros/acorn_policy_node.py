"""acorn_policy_node: a policy (ACT checkpoint, ours or LeRobot's, or the scripted expert) on ROS 2.

A thin adapter around :class:`acorn.deploy.policy_stage.PolicyStage` (its docstring is the
protocol: pairing, lockstep and real time, episodes, the terminal step). Subscribes to the camera
image, the joint state, SIM_STEP, EPISODE_EVENTS and the stack's clock; publishes POLICY_ACTION
(sensor_msgs/JointState, stamped with the observation's stamp), POLICY_CHUNK and, in real time,
POLICY_TRAJECTORY (trajectory_msgs/JointTrajectory, row i at time_from_start = i * DT) and
POLICY_STATUS (``acorn.payloads.PolicyStatus``). Parameters:
:data:`acorn.deploy.policy_stage.PARAMETERS`.

Inputs that cannot be used (image not rgb8 or of the wrong size, joint state of the wrong length
or joint names) are refused with one log line naming the problem, never a traceback. A policy
output that cannot be acted on (:class:`~acorn.errors.InferenceError`: a non-finite chunk, i.e.
corrupt weights) stops the node with one ``error:`` line and exit code
:data:`EXIT_INFERENCE_ERROR`, so the launcher reports the node's death instead of a stall.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from acorn_interfaces.msg import EpisodeEvent
from acorn_interfaces.msg import PolicyStatus as PolicyStatusMessage
from acorn_interfaces.msg import SimStep as SimStepMessage
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, JointState
from trajectory_msgs.msg import JointTrajectory

from acorn import exit_codes, interfaces, topics
from acorn.bag.messages import payload_cdr
from acorn.cdr import flat_codec
from acorn.deploy.policy_stage import PARAMETERS, PolicyStage, PolicyStageConfig, warm_up
from acorn.errors import CdrError, InferenceError
from acorn.payloads import PolicyStatus
from acorn.sim.constants import JOINT_NAMES
from acorn_ros.messages import (
    JOINTS,
    image_array,
    image_problem,
    names_mismatch,
    ns_from_time,
    read_key_values,
    read_or_warn,
    trajectory_message,
)
from acorn_ros.policy_robot_face import PolicyRobotFace
from acorn_ros.qos import CLOCK_QOS, EVENT_SUBSCRIBER_QOS, IMAGE_QOS, STATE_QOS
from acorn_ros.runtime import READY_MESSAGE, StackNode, declare_parameters, run_node, stage_log, use_node_scheduling

NODE_NAME = "acorn_policy_node"
#: Exit code of a node whose policy produced output that cannot be acted on (a non-finite chunk).
EXIT_INFERENCE_ERROR = exit_codes.INFERENCE_ERROR
__all__ = ["EXIT_INFERENCE_ERROR", "NODE_NAME", "PARAMETERS", "AcornPolicyNode", "main"]


def load_deployable_policy(spec: str, device: str = "cpu", task: str | None = None) -> object:
    """``acorn.policy.load_policy(spec)``: a checkpoint's runtime on ``device``, or the expert of ``task``.

    Raises:
        ConfigError: ``device`` names a GPU torch does not see (the node stops at start-up with
            that line and exit code 2, as for any refused parameter).
    """
    from acorn.policy.checkpoint import load_policy
    from acorn.policy.device import resolve_device

    return load_policy(spec, device=resolve_device(device, remedy="set the parameter device to cpu or auto"), task=task)


class AcornPolicyNode(StackNode):
    """Messages in, :class:`PolicyStage` calls; its outputs out as messages."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME, namespace=topics.NAMESPACE)
        self._step_codec = flat_codec(interfaces.SIM_STEP)
        declare_parameters(self, PARAMETERS)
        # first: threads started later inherit it
        use_node_scheduling(self, self.get_parameter("nice").value, self.get_parameter("scheduler").value)
        def value(name: str) -> Any:
            return self.get_parameter(name).value

        self._height: int = value("image_height")
        self._width: int = value("image_width")
        self._label: str = value("policy")
        if value("torch_threads") and self._label != "expert":
            import torch

            torch.set_num_threads(int(value("torch_threads")))
        started = time.perf_counter()
        policy = load_deployable_policy(self._label, value("device"), value("task"))
        load_s = time.perf_counter() - started
        warmup_s = warm_up(policy, self._height, self._width) if value("warmup") else None
        self._robot_face: PolicyRobotFace | None = None
        if value("interface") == "robot":
            self._robot_face = PolicyRobotFace(self, value, policy)
            self.get_logger().info(
                f"{READY_MESSAGE}: policy={self._label} interface=robot joint_map={value('joint_map')}: joint states from "
                f"{value('robot_joint_state_topic')}, camera from {value('robot_image_topic')}, trajectories to "
                f"{value('controller_topic')}; start a run with {self.get_name()}/start_run"
            )
            return
        coeff = float(value("temporal_ensemble_coeff"))
        config = PolicyStageConfig(
            mode=value("mode"), max_observation_age_s=float(value("max_observation_age")),
            temporal_ensemble_coeff=coeff if coeff >= 0.0 else None,
            # A blank observation on an idle machine is answered faster than the running stack's:
            # the warm-up only raises the estimate (it lowered it, and the first episode ran out).
            initial_latency_s=max(float(value("initial_latency")), warmup_s or 0.0),
            margin_steps=int(value("margin_steps")),
            replan_threshold=None if value("replan_threshold") < 0 else int(value("replan_threshold")),
            label=self._label, task=value("task"),
        )
        self._stage = PolicyStage(policy, config, self, stage_log(self))

        self._action_pub = self.create_publisher(JointState, topics.relative(topics.POLICY_ACTION), STATE_QOS)
        self._chunk_pub = self.create_publisher(JointTrajectory, topics.relative(topics.POLICY_CHUNK), STATE_QOS)
        self._trajectory_pub = self.create_publisher(JointTrajectory, topics.relative(topics.POLICY_TRAJECTORY), STATE_QOS)
        self._status_pub = self.create_publisher(PolicyStatusMessage, topics.relative(topics.POLICY_STATUS), STATE_QOS)
        # Any executor order is fine: an observation served before its episode's start event is
        # held by the stage and answered once the event arrives (matched by stamps).
        self.create_subscription(EpisodeEvent, topics.relative(topics.EPISODE_EVENTS), self._on_episode, EVENT_SUBSCRIBER_QOS)
        if config.mode == "realtime":  # in lockstep the sim waits for each command: every age is 0 without it
            self.create_subscription(Clock, topics.relative(topics.CLOCK), self._on_clock, CLOCK_QOS)
        self.create_subscription(SimStepMessage, topics.relative(topics.SIM_STEP), self._on_sim_step, STATE_QOS, raw=True)
        self.create_subscription(JointState, value("joint_state_topic"), self._on_joint_state, STATE_QOS, raw=True)
        self.create_subscription(Image, value("image_topic"), self._on_image, IMAGE_QOS)
        warm = f", warm-up inference {warmup_s * 1e3:.0f} ms" if warmup_s is not None else ""
        where = f", on {policy.device}" if hasattr(policy, "device") else ""  # an ACT runtime's torch device
        self.get_logger().info(
            f"{READY_MESSAGE}: policy={self._label} ({type(policy).__name__}, loaded in {load_s:.2f} s{warm}{where}) "
            f"mode={config.mode} {self._stage.describe()} image={self._height}x{self._width} "
            f"max_observation_age={config.max_observation_age_s} s"
        )


    # -- messages in ------------------------------------------------------------------------

    def _on_clock(self, message: Clock) -> None:
        self._stage.clock(ns_from_time(message.clock))

    def _on_episode(self, message: EpisodeEvent) -> None:
        self._stage.episode_event(read_key_values(message), ns_from_time(message.header.stamp))

    def _on_sim_step(self, data: bytes) -> None:
        read = read_or_warn(self.get_logger(), self._step_codec.read_values, data, "a sim step")
        if read is not None:
            self._stage.sim_step(read[1], read[0])

    def _on_image(self, message: Image) -> None:
        stamp = ns_from_time(message.header.stamp)
        problem = image_problem(message, height=self._height, width=self._width)
        if problem is not None:
            self._stage.refused("image", stamp, problem)
            return
        self._stage.image(stamp, image_array(message).copy())  # (H, W, 3); the message buffer is not ours to keep

    def _on_joint_state(self, data: bytes) -> None:
        try:
            state = JOINTS.decode(data)
        except CdrError as error:
            self._stage.refused("joint_state", -1, str(error))
            return
        problem = names_mismatch(state.names, JOINT_NAMES)
        if problem is None and len(state.position) != len(JOINT_NAMES):
            problem = f"joint state has {len(state.position)} positions, expected {len(JOINT_NAMES)}"
        if problem is None and len(state.velocity) not in (0, len(JOINT_NAMES)):
            problem = f"joint state has {len(state.velocity)} velocities, expected {len(JOINT_NAMES)} or none"
        if problem is not None:
            self._stage.refused("joint_state", state.stamp_ns, problem)
            return
        qvel = state.velocity if len(state.velocity) else np.zeros(len(JOINT_NAMES))
        self._stage.joint_state(state.stamp_ns, state.position, qvel)  # (14,) each, our own copies

    # -- the stage's outputs out (PolicyOutputs) --------------------------------------------

    def action(self, stamp_ns: int, action: np.ndarray) -> None:
        self._action_pub.publish(JOINTS.encode(stamp_ns, action))

    def chunk(self, stamp_ns: int, actions: np.ndarray) -> None:
        self._chunk_pub.publish(trajectory_message(JOINT_NAMES, actions, stamp_ns))

    def trajectory(self, stamp_ns: int, actions: np.ndarray) -> None:
        self._trajectory_pub.publish(trajectory_message(JOINT_NAMES, actions, stamp_ns))

    def status(self, stamp_ns: int, status: PolicyStatus) -> None:
        self._status_pub.publish(payload_cdr(stamp_ns, interfaces.POLICY_STATUS, status.values()))

    def close(self) -> None:
        """Stop the inference worker (real-time mode)."""
        if self._robot_face is None:
            self._stage.close()


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``acorn_policy_node`` (``ros2 run acorn_ros acorn_policy_node``)."""
    try:
        return run_node(AcornPolicyNode, args)
    except InferenceError as error:  # raised by the stage out of a callback; run_node has cleaned up
        print(f"error: {error}", file=sys.stderr, flush=True)
        return EXIT_INFERENCE_ERROR


if __name__ == "__main__":
    raise SystemExit(main())
