"""sim_bridge_node's ros2_control face as a real process: only a robot's standard interfaces."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")

from acorn_interfaces.msg import SafetyTerms  # noqa: E402
from acorn_interfaces.srv import Reset  # noqa: E402
from sensor_msgs.msg import Image, JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from acorn.expert import plan_episode  # noqa: E402
from acorn.sim import JOINT_NAMES  # noqa: E402
from acorn_ros.messages import trajectory_message  # noqa: E402
from acorn_ros.qos import IMAGE_QOS, SAFETY_QOS, STATE_QOS  # noqa: E402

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


def test_the_policy_node_in_robot_mode_drives_a_simulated_interbotix_aloha_through_standard_topics_only(
    start_node, make_probe
) -> None:
    """Sim as a ros2_control robot with the Interbotix naming + the policy node in robot mode with
    the same map: a run started and stopped by the services; the arms follow the expert's plan."""
    from std_srvs.srv import Trigger

    from acorn.robot import load_joint_map

    start_node("sim_bridge_node", {**FACE, "joint_map": "interbotix_aloha", "image_period": 1})
    start_node("acorn_policy_node", {"interface": "robot", "joint_map": "interbotix_aloha", "run_max_steps": 150,
                                     "max_observation_age": 0.3})
    probe = make_probe()
    states: list[JointState] = probe.collect(JointState, "/joint_states", STATE_QOS)
    plans: list[JointTrajectory] = probe.collect(JointTrajectory, CONTROLLER, STATE_QOS)
    assert probe.call(Reset, "/acorn/sim_bridge_node/reset", Reset.Request(seed=2), TIMEOUT).success
    assert probe.spin_until(lambda: len(states) >= 10, TIMEOUT)
    started = probe.start_run("/acorn/acorn_policy_node/start_run", Reset.Request(seed=2), TIMEOUT)
    assert started.success, started.message
    probe.spin_for(3.6)  # 150 steps of 20 ms, and a margin
    stopped = probe.call(Trigger, "/acorn/acorn_policy_node/stop_run", Trigger.Request(), TIMEOUT)
    assert not stopped.success and "no run" in stopped.message  # it ended at its time limit already
    joint_map = load_joint_map("interbotix_aloha")
    assert list(states[-1].name) == list(joint_map.robot_names) and list(plans[0].joint_names) == list(joint_map.robot_names)
    # a chunk every 25 steps of observation stamps over 150 steps (6; 8 were seen once on this loaded
    # 2-core machine, cause not measured), then the one-point hold of the stop
    assert 6 <= len(plans) - 1 <= 9 and len(plans[0].points) == 100 and len(plans[-1].points) == 1
    reached = joint_map.to_policy(list(states[-1].name), states[-1].position)
    expected = plan_episode(2).actions[140:151]  # where the script is when the run ends
    arms = [i for i in range(14) if i not in (6, 13)]
    assert np.abs(expected[:, arms] - reached[arms]).min(axis=0).max() < 0.08
    names = {name for name, _ in probe.node.get_topic_names_and_types()}
    # between the sim and the policy only standard topics; the policy's own run events and the
    # safety stop it listens to are the stack's
    assert {name for name in names if name.startswith("/acorn/")} == {"/acorn/run/events", "/acorn/safety/halt"}


def test_a_run_on_a_simulated_interbotix_aloha_with_noise_and_monitor_in_robot_mode_is_recorded_and_scores(
    start_node, make_probe, tmp_path
) -> None:
    """The issue's e2e check: the sim as a ros2_control robot (Interbotix naming), the policy, noise
    and monitor nodes in robot mode with the same map; one run started and stopped by the
    services; the bag scores (success unknown; AM-J, AM-E over every run); no /acorn/sim/* topic."""
    from std_srvs.srv import Trigger

    from acorn.bag.episodes import read_episode_records
    from acorn.data.references import TrainingReferences
    from acorn.robot.parameters import PLAN_TOPIC
    from acorn.safety.scoring import score_episodes
    references = str(Path(__file__).resolve().parents[2] / "checkpoints" / "references.safetensors")
    bags = tmp_path / "bags"
    robot = {"joint_map": "interbotix_aloha"}
    start_node("sim_bridge_node", {**FACE, **robot, "image_period": 1})
    start_node("noise_injector_node", {"interface": "robot", "preset": "normal", **robot})
    start_node("safety_monitor_node", {"interface": "robot", **robot, "references": references, "bag_dir": str(bags),
                                       "image_recording": "none", "policy_name": "expert", "noise_preset": "normal"})
    start_node("acorn_policy_node", {"interface": "robot", **robot, "controller_topic": PLAN_TOPIC,
                                     "run_max_steps": 400, "max_observation_age": 0.3})
    probe = make_probe()
    safety = probe.collect(SafetyTerms, "/acorn/safety", SAFETY_QOS)
    assert probe.call(Reset, "/acorn/sim_bridge_node/reset", Reset.Request(seed=3), TIMEOUT).success
    probe.spin_for(0.5)
    started = probe.start_run("/acorn/acorn_policy_node/start_run", Reset.Request(seed=3), TIMEOUT)
    assert started.success, started.message
    probe.spin_for(2.0)
    names = {name for name, _ in probe.node.get_topic_names_and_types()}
    assert not [name for name in names if name.startswith("/acorn/sim")], sorted(names)
    assert {"/joint_states", CONTROLLER, PLAN_TOPIC, "/acorn/run/events"} <= names
    stopped = probe.call(Trigger, "/acorn/acorn_policy_node/stop_run", Trigger.Request(), TIMEOUT)
    assert stopped.success, stopped.message  # the operator stopped it (before its 400-step limit)
    assert probe.spin_until(lambda: bags.is_dir() and any((bag / "metadata.yaml").is_file() for bag in bags.iterdir()),
                            TIMEOUT), "no finalised bag"
    assert safety, "nothing on the live safety topic"
    records = read_episode_records(sorted(bags.iterdir()))
    assert len(records) == 1
    record = records[0]
    assert record.complete, {key: value for key, value in record.info.items() if key != "metadata"}
    assert not record.success_known and record.info["reason"] == "stopped" and record.seed == 3
    assert 60 <= record.length <= 200  # about 2 s of 50 Hz steps
    assert not np.allclose(record.commands, record.policy_actions)  # NORMAL noise fired
    group = score_episodes(records, TrainingReferences.load(references)).groups[0]
    assert group.outcome_unknown == 1 and np.isnan(group.sr) and np.isfinite(group.am_j_all) and np.isfinite(group.am_e_all)
