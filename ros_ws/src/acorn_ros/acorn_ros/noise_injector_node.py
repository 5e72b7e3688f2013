"""noise_injector_node: the paper's Gaussian action noise between the policy and the sim.

A thin adapter around :class:`acorn.deploy.noise_stage.NoiseStage` (its docstring is the
protocol: the noise of (seed, step), waiting for SIM_STEP and the episode start, lockstep
self-healing, real-time plans). Lockstep: POLICY_ACTION in, COMMAND out (same stamp). Real time:
POLICY_TRAJECTORY in, COMMAND_TRAJECTORY out. Both: SIM_STEP and EPISODE_EVENTS in, one
NOISE_EVENT per step out.

Parameters (:data:`acorn.deploy.noise_stage.PARAMETERS`): ``mode`` (lockstep or realtime),
``preset`` (none, light, normal, heavy or custom), ``p`` and ``sigma`` (only with ``preset:
custom``; -1 means unset), ``interface`` (stack, or robot: :class:`RobotNoiseFace`). Invalid
values stop the node at start-up with one line.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from acorn_interfaces.msg import EpisodeEvent, NoiseEvent
from acorn_interfaces.msg import SimStep as SimStepMessage
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from acorn import interfaces, topics
from acorn.bag.messages import payload_cdr
from acorn.cdr import flat_codec, joint_state_codec
from acorn.deploy.noise_stage import PARAMETERS, Command, NoiseStage, Plan, noise_spec_from_parameters
from acorn.noise import NoiseSpec
from acorn.payloads import NoiseEventMessage
from acorn.robot.joint_map import load_joint_map
from acorn.robot.run_noise import RobotPlan, RunNoise
from acorn_ros.messages import (
    JOINTS,
    float_array,
    ns_from_time,
    read_key_values,
    read_or_warn,
    trajectory_contents,
)
from acorn_ros.qos import EVENT_SUBSCRIBER_QOS, STATE_QOS
from acorn_ros.runtime import READY_MESSAGE, StackNode, declare_parameters, run_node, stage_log, use_node_scheduling

NODE_NAME = "noise_injector_node"
__all__ = ["NODE_NAME", "PARAMETERS", "NoiseInjectorNode", "main", "noise_spec_from_parameters"]


class NoiseInjectorNode(StackNode):
    """POLICY_ACTION -> perturb -> COMMAND, with one NOISE_EVENT per step."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME, namespace=topics.NAMESPACE)
        self._step_codec = flat_codec(interfaces.SIM_STEP)
        declare_parameters(self, PARAMETERS)
        # first: threads started later inherit it
        use_node_scheduling(self, self.get_parameter("nice").value, self.get_parameter("scheduler").value)
        spec = noise_spec_from_parameters(
            self.get_parameter("preset").value, self.get_parameter("p").value, self.get_parameter("sigma").value
        )
        if self.get_parameter("interface").value == "robot":
            self._robot = RobotNoiseFace(self, spec)
            return
        realtime = self.get_parameter("mode").value == "realtime"
        self._stage = NoiseStage(spec, self, stage_log(self), realtime=realtime)
        self._event_pub = self.create_publisher(NoiseEvent, topics.relative(topics.NOISE_EVENT), STATE_QOS)
        if realtime:
            self._trajectory_pub = self.create_publisher(JointTrajectory, topics.relative(topics.COMMAND_TRAJECTORY), STATE_QOS)
            self.create_subscription(JointTrajectory, topics.relative(topics.POLICY_TRAJECTORY), self._on_trajectory, STATE_QOS)
        else:
            self._command_pub = self.create_publisher(JointState, topics.relative(topics.COMMAND), STATE_QOS)
            self.create_subscription(JointState, topics.relative(topics.POLICY_ACTION), self._on_action, STATE_QOS, raw=True)
        self.create_subscription(SimStepMessage, topics.relative(topics.SIM_STEP), self._on_sim_step, STATE_QOS, raw=True)
        self.create_subscription(EpisodeEvent, topics.relative(topics.EPISODE_EVENTS), self._on_episode_event, EVENT_SUBSCRIBER_QOS)
        self.get_logger().info(
            f"{READY_MESSAGE}: noise {spec.name} (p={spec.p}, sigma={spec.sigma}) mode={self.get_parameter('mode').value}"
        )


    # -- messages in ------------------------------------------------------------------------

    def _on_sim_step(self, data: bytes) -> None:
        read = read_or_warn(self.get_logger(), self._step_codec.read_values, data, "a sim step")
        if read is not None:
            self._stage.sim_step(read[1], read[0])

    def _on_episode_event(self, message: EpisodeEvent) -> None:
        self._stage.episode_event(read_key_values(message))

    def _on_action(self, data: bytes) -> None:
        action = read_or_warn(self.get_logger(), JOINTS.decode, data, "an action")
        if action is not None:
            self._stage.action(action.stamp_ns, Command(list(action.names), action.position))

    def _on_trajectory(self, message: JointTrajectory) -> None:
        names, points, _times = trajectory_contents(message)
        self._stage.trajectory(ns_from_time(message.header.stamp), Plan(names, points, message))

    # -- the stage's outputs out (NoiseOutputs) ---------------------------------------------

    def command(self, stamp_ns: int, names: Sequence[str], command: np.ndarray) -> None:
        self._command_pub.publish(joint_state_codec(tuple(names)).encode(stamp_ns, command))

    def event(self, stamp_ns: int, event: NoiseEventMessage) -> None:
        self._event_pub.publish(payload_cdr(stamp_ns, interfaces.NOISE_EVENT, event.values()))

    def trajectory(self, stamp_ns: int, plan: Plan, noised: np.ndarray | None) -> None:
        message = plan.original
        assert isinstance(message, JointTrajectory)  # the plans this node hands its stage
        if noised is not None:
            for point, row in zip(message.points, noised, strict=True):  # names, stamp and times go on as received
                point.positions = float_array(row)
        self._trajectory_pub.publish(message)


class RobotNoiseFace:
    """The robot mode (``interface:=robot``): a thin adapter around
    :class:`acorn.robot.run_noise.RunNoise` (its docstring is the behaviour). JointTrajectory in on
    ``plan_topic``, out on ``controller_topic`` (names, stamp and times as received), the runs from
    RUN_EVENTS; no sim topic, no noise events (the bag holds both the plans and what the controller
    was sent)."""

    def __init__(self, node: StackNode, spec: NoiseSpec) -> None:
        def value(name: str) -> Any:
            return node.get_parameter(name).value

        self._core = RunNoise(spec, load_joint_map(value("joint_map")), self._forward, stage_log(node))
        self._pub = node.create_publisher(JointTrajectory, value("controller_topic"), STATE_QOS)
        node.create_subscription(JointTrajectory, value("plan_topic"), self._on_plan, STATE_QOS)
        node.create_subscription(EpisodeEvent, topics.relative(topics.RUN_EVENTS), self._on_run_event, EVENT_SUBSCRIBER_QOS)
        node.get_logger().info(
            f"{READY_MESSAGE}: noise {spec.name} (p={spec.p}, sigma={spec.sigma}) interface=robot: plans from "
            f"{value('plan_topic')} to {value('controller_topic')}, joint_map={value('joint_map')}"
        )

    def _on_run_event(self, message: EpisodeEvent) -> None:
        self._core.run_event(read_key_values(message), ns_from_time(message.header.stamp))

    def _on_plan(self, message: JointTrajectory) -> None:
        names, points, times = trajectory_contents(message)
        if len({len(point) for point in points}) > 1:  # ragged: the controller refuses it whole, as it should
            self._forward(RobotPlan(0, names, times, np.zeros((0, 0)), message), None)
            return
        self._core.plan(RobotPlan(ns_from_time(message.header.stamp), names, times,
                                  np.array(points, dtype=np.float64).reshape(len(times), -1), message))

    def _forward(self, plan: RobotPlan, noised: np.ndarray | None) -> None:
        message = plan.original
        assert isinstance(message, JointTrajectory)  # the plans this face hands its core
        if noised is not None:
            for point, row in zip(message.points, noised, strict=True):
                point.positions = float_array(row)
        self._pub.publish(message)


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``noise_injector_node`` (``ros2 run acorn_ros noise_injector_node``)."""
    return run_node(NoiseInjectorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
