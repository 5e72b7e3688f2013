"""The policy on another host: two network namespaces this test creates, a veth pair between them,
DDS discovery for it (acorn.environment.across_hosts), and a one-way latency added in user space
by a delaying relay on the policy's host (this kernel has no netem). Root only."""

from __future__ import annotations

import os
import re
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")

from acorn.environment import across_hosts  # noqa: E402
from acorn.launcher.processes import NodeProcess  # noqa: E402
from acorn_ros.tools.netns import Hosts, NetnsError, can_make_namespaces, in_namespace  # noqa: E402
from acorn_ros.tools.netns import two_hosts as netns_hosts  # noqa: E402
from ros_support import node_command  # noqa: E402

pytestmark = [pytest.mark.ros, pytest.mark.slow]
REPO = Path(__file__).resolve().parents[2]
READY_S = 90.0
DELAY_MS = 50.0
ROBOT = {"joint_map": "interbotix_aloha"}


@pytest.fixture
def two_hosts() -> Iterator[Hosts]:
    """The robot's and the policy's network namespaces, removed after."""
    why = can_make_namespaces()
    if why:
        pytest.skip(why)
    try:
        with netns_hosts(f"{os.getpid() % 100000}") as hosts:
            yield hosts
    except NetnsError as error:
        pytest.skip(f"network namespaces cannot be made here: {error}")


def test_the_policy_on_another_host_behind_50_ms_each_way_drives_a_run_that_records_and_scores(
    two_hosts, ros_env, tmp_path
) -> None:
    from acorn.bag.episodes import read_episode_records
    from acorn.data.references import TrainingReferences
    from acorn.safety.scoring import score_episodes

    robot_ns, gpu_ns = two_hosts.robot, two_hosts.policy
    env = across_hosts(dict(ros_env))
    references = str(REPO / "checkpoints" / "references.safetensors")
    bags = tmp_path / "bags"
    started: list[NodeProcess] = []

    def start(namespace: str, name: str, command: list[str]) -> NodeProcess:
        process = NodeProcess.start(name, in_namespace(namespace, command), env=env,
                                    log_path=tmp_path / f"{name}.log")
        started.append(process)
        if not process.wait_for_output("ready", READY_S):
            pytest.fail(f"{name} did not become ready:\n{process.log_tail(30)}")
        return process

    def cli(*args: str) -> str:
        result = subprocess.run(in_namespace(robot_ns, [str(REPO / ".venv/bin/ros2"), *args]), env=env,
                                capture_output=True, text=True, timeout=60)
        assert result.returncode == 0, result.stdout + result.stderr
        return result.stdout

    relays = ["sensor_msgs/msg/JointState /joint_states /relayed/joint_states",
              "sensor_msgs/msg/Image /camera/top/image_raw /relayed/image",
              "trajectory_msgs/msg/JointTrajectory /relayed/plan /acorn/policy/trajectory"]
    try:
        start(robot_ns, "sim", node_command("sim_bridge_node", {"interface": "ros2_control", **ROBOT, "image_height": 48,
                                                                 "image_width": 64, "image_period": 1}))
        start(robot_ns, "noise", node_command("noise_injector_node", {"interface": "robot", "preset": "normal", **ROBOT}))
        start(robot_ns, "monitor", node_command("safety_monitor_node", {
            "interface": "robot", **ROBOT, "references": references, "bag_dir": str(bags), "image_recording": "none",
            "policy_name": "expert", "noise_preset": "normal"}))
        relay = start(gpu_ns, "relay", [str(REPO / ".venv/bin/python"), "-m", "acorn_ros.tools.delay_relay", "--ros-args",
                                        "-p", f"delay_ms:={DELAY_MS}", "-p", "relays:=" + str(relays)])
        start(gpu_ns, "policy", node_command("acorn_policy_node", {
            "interface": "robot", **ROBOT, "robot_joint_state_topic": "/relayed/joint_states",
            "robot_image_topic": "/relayed/image", "controller_topic": "/relayed/plan", "max_observation_age": 2.0,
            "run_max_steps": 3000}))  # the operator's stop ends it (each ros2 CLI call takes seconds here)
        # max_observation_age 2 s, not the 0.5 s a robot would use: in a loaded fresh-clone CI run
        # with 0.5 s the run stopped as stale before the operator's stop (cause not measured: six
        # processes on two cores); the staleness stop itself is tested in tests/robot/.
        assert "success=True" in cli("service", "call", "/acorn/sim_bridge_node/reset", "acorn_interfaces/srv/Reset", "{seed: 4}")
        time.sleep(1.0)
        reply = cli("service", "call", "/acorn/acorn_policy_node/start_run", "acorn_interfaces/srv/Reset", "{seed: 4}")
        assert "success=True" in reply, reply
        time.sleep(3.0)
        reply = cli("service", "call", "/acorn/acorn_policy_node/stop_run", "std_srvs/srv/Trigger")
        assert "success=True" in reply, reply
        topics = cli("topic", "list").split()
        assert not [name for name in topics if name.startswith("/acorn/sim")], topics
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and not any(bags.glob("*/metadata.yaml")):
            time.sleep(0.2)
    finally:
        for process in reversed(started):
            process.stop(interrupt_timeout=10.0)
            print(f"--- {process.name} ---\n{process.log_tail(30)}")
    holds = re.findall(r"(\S+) -> (\S+): (\d+) message\(s\) relayed, hold median ([\d.]+) ms", relay.log_text())
    assert len(holds) == 3, relay.log_text()
    for source, _target, count, median in holds:  # the latency was there, both ways (a plan every 25 steps)
        assert int(count) > (3 if source == "/relayed/plan" else 50) and float(median) >= DELAY_MS, (source, count, median)
    records = read_episode_records(sorted(bags.iterdir()))
    assert len(records) == 1 and records[0].complete, {k: v for k, v in records[0].info.items() if k != "metadata"}
    record = records[0]
    assert record.length > 80 and not np.allclose(record.commands, record.policy_actions)
    group = score_episodes(records, TrainingReferences.load(references)).groups[0]
    assert np.isfinite(group.am_j_all) and group.outcome_unknown == 1
