"""acorn_policy_node's robot mode (``interface:=robot``): the policy on a robot's standard interfaces.

A thin adapter around :class:`acorn.robot.policy_run.RobotRun` (its docstring is the behaviour):
``sensor_msgs/JointState`` from ``robot_joint_state_topic`` and ``sensor_msgs/Image`` (rgb8) from
``robot_image_topic``, converted through ``joint_map``; chunks out as
``trajectory_msgs/JointTrajectory`` on ``controller_topic``; a 50 Hz timer on the node's clock. The
operator starts a run with ``~/start_run`` (acorn_interfaces/srv/Reset: the seed the scripted
expert plans from, or ``NEXT_SEED``; ``success`` false with the reason when the run cannot start)
and stops it with ``~/stop_run`` (std_srvs/Trigger); the run's start and end go out on RUN_EVENTS
(acorn_interfaces/EpisodeEvent, transient local). No ``/acorn/sim/*`` topic is read.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from acorn_interfaces.msg import EpisodeEvent
from acorn_interfaces.srv import Reset
from rclpy.node import Node
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from acorn import interfaces, topics
from acorn.bag.messages import payload_cdr
from acorn.payloads import EpisodeEvent as RunEvent
from acorn.robot.joint_map import JointMapError, load_joint_map
from acorn.robot.policy_run import RobotRun, RobotRunConfig
from acorn_ros.messages import image_array, image_problem, ns_from_time, time_from_ns
from acorn_ros.qos import EVENT_QOS, IMAGE_QOS, STATE_QOS
from acorn_ros.runtime import stage_log

START_SERVICE = "~/start_run"
STOP_SERVICE = "~/stop_run"
NANOSECONDS_PER_SECOND = 1_000_000_000


class PolicyRobotFace:
    """The subscriptions, publisher, services and timer of the robot mode on ``node``."""

    def __init__(self, node: Node, value: Callable[[str], Any], policy: object) -> None:
        self._node = node
        config = RobotRunConfig(max_steps=int(value("run_max_steps")), start_tolerance=float(value("start_tolerance")),
                                max_observation_age_s=float(value("max_observation_age")),
                                replan_steps=int(value("replan_steps")), execute_steps=int(value("execute_steps")))
        self.run = RobotRun(policy, load_joint_map(value("joint_map")), config, self, stage_log(node), clock=self._now_ns)
        self._trajectory_pub = node.create_publisher(JointTrajectory, value("controller_topic"), STATE_QOS)
        self._event_pub = node.create_publisher(EpisodeEvent, topics.relative(topics.RUN_EVENTS), EVENT_QOS)
        node.create_subscription(JointState, value("robot_joint_state_topic"), self._on_joint_state, STATE_QOS)
        node.create_subscription(Image, value("robot_image_topic"), self._on_image, IMAGE_QOS)
        node.create_subscription(String, topics.relative(topics.HALT), self._on_halt, STATE_QOS)
        node.create_service(Reset, START_SERVICE, self._on_start)
        node.create_service(Trigger, STOP_SERVICE, self._on_stop)
        node.create_timer(0.02, self._tick)

    def _now_ns(self) -> int:
        return int(self._node.get_clock().now().nanoseconds)

    def _tick(self) -> None:
        self.run.tick(self._now_ns())

    def _on_joint_state(self, message: JointState) -> None:
        try:
            self.run.joint_state(ns_from_time(message.header.stamp), list(message.name), message.position,
                                 message.velocity)
        except JointMapError as error:
            self._node.get_logger().error(str(error), throttle_duration_sec=5.0)

    def _on_image(self, message: Image) -> None:
        problem = image_problem(message)
        if problem is not None:
            self._node.get_logger().warning(f"ignoring a camera frame: {problem}", throttle_duration_sec=5.0)
            return
        self.run.image(ns_from_time(message.header.stamp), image_array(message))

    def _on_halt(self, message: String) -> None:
        if self.run.running:
            self._node.get_logger().warning(f"safety stop: {message.data}")
            self.run.stop(f"halted: {message.data}", self._now_ns())

    def _on_start(self, request: Reset.Request, response: Reset.Response) -> Reset.Response:
        seed = None if request.seed == Reset.Request.NEXT_SEED else int(request.seed)
        refused = self.run.start(self._now_ns(), seed)
        response.success = refused is None
        response.message = refused or "run started"
        response.seed = -1 if seed is None else seed
        response.episode_id = -1
        return response

    def _on_stop(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        running = self.run.running
        self.run.stop("stopped", self._now_ns())
        response.success = running
        response.message = "run stopped" if running else "no run was going on"
        return response

    # -- RobotRun's outputs (RunOutputs) ----------------------------------------------------

    def trajectory(self, stamp_ns: int, names: Sequence[str], times_ns: Sequence[int], points: np.ndarray) -> None:
        message = JointTrajectory(joint_names=list(names))
        message.header.stamp = time_from_ns(stamp_ns)
        for time_ns, positions in zip(times_ns, points, strict=True):
            point = JointTrajectoryPoint(positions=[float(v) for v in positions])
            point.time_from_start.sec, point.time_from_start.nanosec = divmod(int(time_ns), NANOSECONDS_PER_SECOND)
            message.points.append(point)
        self._trajectory_pub.publish(message)

    def run_event(self, stamp_ns: int, event: RunEvent) -> None:
        self._event_pub.publish(payload_cdr(stamp_ns, interfaces.EPISODE_EVENT, event.values()))
