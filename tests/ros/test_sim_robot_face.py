"""sim_bridge_node's ros2_control face as a real process: only a robot's standard interfaces."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rclpy")

from acorn_interfaces.srv import Reset  # noqa: E402
from sensor_msgs.msg import Image, JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from acorn.expert import plan_episode  # noqa: E402
from acorn.sim import JOINT_NAMES  # noqa: E402
from acorn_ros.messages import trajectory_message  # noqa: E402
from acorn_ros.qos import IMAGE_QOS, STATE_QOS  # noqa: E402

pytestmark = pytest.mark.ros
TIMEOUT = 15.0
FACE = {"interface": "ros2_control", "image_height": 48, "image_width": 64, "image_period": 5}  # the sim's naming
CONTROLLER = "/arm_controller/joint_trajectory"


def test_the_sim_as_a_ros2_control_robot_follows_a_trajectory_and_shows_only_standard_topics(
    start_node, make_probe
) -> None:
    start_node("sim_bridge_node", FACE)
    probe = make_probe()
    states: list[JointState] = probe.collect(JointState, "/joint_states", STATE_QOS)
    images: list[Image] = probe.collect(Image, "/camera/top/image_raw", IMAGE_QOS)
    plan_pub = probe.node.create_publisher(JointTrajectory, CONTROLLER, STATE_QOS)
    probe.wait_for_subscribers(plan_pub, 1, TIMEOUT)
    response = probe.call(Reset, "/acorn/sim_bridge_node/reset", Reset.Request(seed=1), TIMEOUT)
    assert response.success and response.seed == 1, response.message
    assert probe.spin_until(lambda: len(states) >= 5, TIMEOUT), "no joint states after the reset"
    plan = plan_episode(1).actions[:100]  # the first 2 s of the expert's transfer: reach toward the cube
    plan_pub.publish(trajectory_message(JOINT_NAMES, plan, 0))  # stamp 0: start now, point k at k * DT
    probe.spin_for(2.6)
    last = states[-1]
    assert list(last.name) == list(JOINT_NAMES)
    arms = [i for i in range(14) if i not in (6, 13)]
    np.testing.assert_allclose(np.array(last.position)[arms], plan[-1][arms], atol=0.05)  # the servos got there
    stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in states[-50:]]
    assert 0.015 < float(np.median(np.diff(stamps))) < 0.025  # 50 Hz on the robot's clock
    assert images and images[-1].height == 48
    names = {name for name, _ in probe.node.get_topic_names_and_types()}
    assert not [name for name in names if name.startswith("/acorn/")], sorted(names)
    assert {"/joint_states", "/camera/top/image_raw", CONTROLLER} <= names
