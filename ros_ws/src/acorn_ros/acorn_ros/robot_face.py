"""sim_bridge_node's ros2_control face: the sim shown as a robot (``interface:=ros2_control``).

A thin adapter around :class:`acorn.robot.sim_robot.SimRobot` (its docstring is the behaviour):
a free-running ``control_rate`` timer; ``sensor_msgs/JointState`` on ``robot_joint_state_topic``
(``/joint_states``, as joint_state_broadcaster publishes it) and ``sensor_msgs/Image`` on
``robot_image_topic`` stamped with the node's clock, in the names and units of ``joint_map``; ``trajectory_msgs/JointTrajectory`` taken on
``controller_topic`` with joint_trajectory_controller's semantics; the reset a service,
``~/reset`` (acorn_interfaces/srv/Reset, the seed in the request; ``NEXT_SEED`` takes the ``seed``
parameter); ``~/task_outcome`` (std_srvs/Trigger) tells the sim's judgement since the reset (success,
max reward, missed steps: for benchmarks, a robot has none). None of the stack's ``/acorn/sim/*``
topics, no sim clock.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from acorn_interfaces.srv import Reset
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Image, JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from acorn.robot.joint_map import load_joint_map
from acorn.robot.sim_robot import SimRobot
from acorn.sim import AlohaSim, SimConfig
from acorn_ros.messages import image_message, ns_from_time, time_from_ns, trajectory_contents
from acorn_ros.qos import IMAGE_QOS, STATE_QOS
from acorn_ros.runtime import stage_log

#: The reset service's name, relative to the node (``/<namespace>/sim_bridge_node/reset``).
RESET_SERVICE = "~/reset"
#: The sim's judgement since the reset (std_srvs/Trigger; its message a JSON object of
#: :meth:`acorn.robot.sim_robot.SimRobot.outcome`): for benchmarks and tests, a robot has none.
OUTCOME_SERVICE = "~/task_outcome"


class RobotFace:
    """The publishers, subscription, service and timer of the robot face on ``node``."""

    def __init__(self, node: Node, value: Callable[[str], Any]) -> None:
        self._node = node
        self._camera_frame_id: str = value("camera_frame_id")
        sim = AlohaSim(SimConfig(
            task=value("task"), image_height=value("image_height"), image_width=value("image_width"),
            max_steps=value("max_steps"), end_on_success=False, render_quality=value("render_quality"),
            render_images=value("publish_images"), image_period=value("image_period"),
        ))
        self.robot = SimRobot(sim, self, stage_log(node), load_joint_map(value("joint_map")))
        self._joint_pub = node.create_publisher(JointState, value("robot_joint_state_topic"), STATE_QOS)
        self._image_pub = node.create_publisher(Image, value("robot_image_topic"), IMAGE_QOS)
        node.create_subscription(JointTrajectory, value("controller_topic"), self._on_trajectory, STATE_QOS)
        node.create_service(Reset, RESET_SERVICE, self._on_reset)
        node.create_service(Trigger, OUTCOME_SERVICE, self._on_outcome)
        node.create_timer(1.0 / value("control_rate"), self._tick)

    def _now_ns(self) -> int:
        return int(self._node.get_clock().now().nanoseconds)

    def _tick(self) -> None:
        self.robot.control_tick(self._now_ns())

    def _on_trajectory(self, message: JointTrajectory) -> None:
        names, points, times_ns = trajectory_contents(message)
        self.robot.trajectory(ns_from_time(message.header.stamp), names, times_ns, points, self._now_ns())

    def _on_reset(self, request: Reset.Request, response: Reset.Response) -> Reset.Response:
        node = self._node
        seed = int(node.get_parameter("seed").value) if request.seed == Reset.Request.NEXT_SEED else int(request.seed)
        response.episode_id, response.seed = -1, seed
        if seed < 0:
            response.success = False
            response.message = f"seed {request.seed} refused: give a seed >= 0, or {Reset.Request.NEXT_SEED} for the `seed` parameter"
            return response
        self.robot.reset(seed, self._now_ns())
        node.set_parameters([Parameter("seed", Parameter.Type.INTEGER, seed + 1)])
        response.success = True
        return response

    def _on_outcome(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success = self.robot.seed is not None
        response.message = json.dumps(self.robot.outcome()) if response.success else "not reset yet"
        return response

    # -- SimRobot's outputs (RobotOutputs) --------------------------------------------------

    def joint_state(self, stamp_ns: int, names: Sequence[str], position: np.ndarray, velocity: np.ndarray) -> None:
        message = JointState(name=list(names), position=position.tolist(), velocity=velocity.tolist())
        message.header.stamp = time_from_ns(stamp_ns)
        self._joint_pub.publish(message)

    def image(self, stamp_ns: int, frame: np.ndarray) -> None:
        self._image_pub.publish(image_message(frame, stamp_ns, frame_id=self._camera_frame_id))

    def close(self) -> None:
        self.robot.sim.close()
