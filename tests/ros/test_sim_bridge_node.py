"""sim_bridge_node as a real process, observed and driven from the test process over DDS."""

from __future__ import annotations

import math
import signal
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rclpy")

from acorn_interfaces.msg import ChunkSwitch  # noqa: E402
from acorn_interfaces.msg import EpisodeEvent as EpisodeEventMessage  # noqa: E402
from acorn_interfaces.msg import SimStep as SimStepMessage  # noqa: E402
from acorn_interfaces.srv import Reset  # noqa: E402
from geometry_msgs.msg import PoseArray  # noqa: E402
from sensor_msgs.msg import Image, JointState  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from acorn import topics  # noqa: E402
from acorn.launcher.processes import NodeProcess  # noqa: E402
from acorn.sim import JOINT_NAMES, command_limits  # noqa: E402
from acorn_ros.launcher.domain import lease_domain  # noqa: E402
from acorn_ros.messages import (  # noqa: E402
    DT_NS,
    image_array,
    image_problem,
    joint_positions,
    joint_state_message,
    ns_from_time,
    read_key_values,
)
from acorn_ros.qos import EVENT_SUBSCRIBER_QOS, IMAGE_QOS, STATE_QOS  # noqa: E402
from ros_support import READY_TIMEOUT_S, Probe, node_command, node_env  # noqa: E402

pytestmark = pytest.mark.ros
TIMEOUT = 15.0
SMALL_IMAGE = {"image_height": 48, "image_width": 64}


class Rig:
    """A sim node plus the probe subscriptions every test here needs."""

    def __init__(self, probe: Probe) -> None:
        self.probe = probe
        self.joint_states: list[JointState] = probe.collect(JointState, topics.JOINT_STATES, STATE_QOS)
        self.steps: list[SimStepMessage] = probe.collect(SimStepMessage, topics.SIM_STEP, STATE_QOS)
        self.events: list[EpisodeEventMessage] = probe.collect(EpisodeEventMessage, topics.EPISODE_EVENTS, EVENT_SUBSCRIBER_QOS)
        self.command_pub = probe.node.create_publisher(JointState, topics.COMMAND, STATE_QOS)
        self.halt_pub = probe.node.create_publisher(String, topics.HALT, STATE_QOS)

    def reset(self, seed: int = Reset.Request.NEXT_SEED) -> tuple[int, int]:
        """``(episode_id, seed)`` of a reset to ``seed`` (a bare call by default)."""
        response = self.probe.call(Reset, topics.RESET_SERVICE, Reset.Request(seed=seed), TIMEOUT)
        assert response.success, response.message
        return response.episode_id, response.seed

    def latest_step(self) -> dict[str, str]:
        return read_key_values(self.steps[-1])

    def wait_for_steps(self, count: int) -> None:
        assert self.probe.spin_until(lambda: len(self.steps) >= count, TIMEOUT), f"only {len(self.steps)} steps"

    def current_stamp(self) -> int:
        return ns_from_time(self.steps[-1].header.stamp)

    def send(self, positions: Any, stamp_ns: int, names: tuple[str, ...] = JOINT_NAMES) -> None:
        self.command_pub.publish(joint_state_message(names, positions, stamp_ns))

    def end_event(self, episode_id: int | None = None) -> dict[str, str]:
        """The newest end event (of ``episode_id`` if given: a reset's end of the one before may
        come after the events were cleared)."""
        def ends() -> list[dict[str, str]]:
            values = [read_key_values(e) for e in self.events if e.event == EpisodeEventMessage.END]
            return [v for v in values if episode_id is None or v["episode_id"] == str(episode_id)]
        assert self.probe.spin_until(lambda: bool(ends()), TIMEOUT), "no episode end event"
        return ends()[-1]


@pytest.fixture
def make_rig(make_probe):
    """Rig factory: call it after starting the node (see conftest's ``make_probe``)."""
    return lambda: Rig(make_probe())


def test_node_publishes_a_480x640_rgb_image_and_a_14_joint_state_with_one_stamp(start_node, make_rig) -> None:
    start_node("sim_bridge_node", {"seed": 3})
    rig = make_rig()
    probe = rig.probe
    images: list[Image] = probe.collect(Image, topics.CAMERA_IMAGE, IMAGE_QOS)
    poses: list[PoseArray] = probe.collect(PoseArray, topics.EE_POSES, STATE_QOS)
    rig.reset()
    # Best-effort images may miss the first publication; the lockstep re-send brings it.
    assert probe.spin_until(lambda: images and rig.joint_states and poses, TIMEOUT)
    image, joints = images[0], rig.joint_states[0]
    assert image_problem(image, height=480, width=640) is None
    assert image_array(image).shape == (480, 640, 3)
    assert list(joints.name) == list(JOINT_NAMES)
    assert len(joints.position) == 14 and len(joints.velocity) == 14
    assert len(poses[0].poses) == 2
    stamp = ns_from_time(joints.header.stamp)
    assert ns_from_time(image.header.stamp) == stamp == ns_from_time(poses[0].header.stamp)
    assert stamp > 0 and stamp % DT_NS == 0


def test_reset_uses_the_seed_parameter_then_increments_it(start_node, make_rig) -> None:
    start_node("sim_bridge_node", {"seed": 7, **SMALL_IMAGE})
    rig = make_rig()
    assert rig.reset() == (0, 7)
    assert rig.reset() == (1, 8)
    assert rig.probe.spin_until(
        lambda: len([e for e in rig.events if read_key_values(e)["event"] == "start"]) >= 2, TIMEOUT
    )
    starts = [read_key_values(e) for e in rig.events if read_key_values(e)["event"] == "start"]
    assert [s["seed"] for s in starts[-2:]] == ["7", "8"]
    # the first episode was ended by the second reset
    assert any(read_key_values(e)["reason"] == "reset" for e in rig.events)


def test_lockstep_advances_exactly_one_step_per_command_for_the_current_stamp(start_node, make_rig) -> None:
    start_node("sim_bridge_node", {"seed": 0, **SMALL_IMAGE})
    rig = make_rig()
    rig.reset()
    rig.wait_for_steps(1)
    assert rig.probe.spin_until(lambda: bool(rig.joint_states), TIMEOUT)
    hold = joint_positions(rig.joint_states[-1])
    for expected_step in (1, 2, 3):
        stamp = rig.current_stamp()
        rig.send(hold, stamp)
        rig.send(hold, stamp)  # a duplicate for the same observation must not step again
        assert rig.probe.spin_until(lambda n=expected_step: rig.latest_step()["step"] == str(n), TIMEOUT)
        assert ns_from_time(rig.steps[-1].header.stamp) == stamp + DT_NS
    rig.probe.spin_for(0.6)  # longer than the re-send period: re-sends repeat step 3, never advance
    assert {read_key_values(s)["step"] for s in rig.steps} == {"0", "1", "2", "3"}


def test_a_reset_to_a_named_seed_runs_it_and_moves_the_parameter_past_it(start_node, make_rig) -> None:
    start_node("sim_bridge_node", {"seed": 7, **SMALL_IMAGE})
    rig = make_rig()
    assert rig.reset(42) == (0, 42)
    assert rig.reset() == (1, 43)  # a bare reset goes on from the named seed
    refused = rig.probe.call(Reset, topics.RESET_SERVICE, Reset.Request(seed=-5), TIMEOUT)
    assert not refused.success and refused.episode_id == -1 and "give a seed >= 0" in refused.message
    assert rig.probe.spin_until(
        lambda: len([e for e in rig.events if read_key_values(e)["event"] == "start"]) >= 2, TIMEOUT)
    starts = [read_key_values(e) for e in rig.events if read_key_values(e)["event"] == "start"]
    assert [s["seed"] for s in starts] == ["42", "43"]  # the refused call started nothing


def test_lockstep_resends_the_current_observation_to_a_late_subscriber(start_node, make_probe) -> None:
    start_node("sim_bridge_node", {"seed": 0, "resend_period": 0.2, **SMALL_IMAGE})
    probe = make_probe()
    response = probe.call(Reset, topics.RESET_SERVICE, Reset.Request(), TIMEOUT)
    assert response.success
    probe.spin_for(0.3)
    late: list[JointState] = probe.collect(JointState, topics.JOINT_STATES, STATE_QOS)
    assert probe.spin_until(lambda: bool(late), TIMEOUT), "late subscriber never got an observation"


def test_halt_ends_the_episode_as_failed_with_the_reason(start_node, make_rig) -> None:
    start_node("sim_bridge_node", {"seed": 0, **SMALL_IMAGE})
    rig = make_rig()
    rig.reset()
    rig.wait_for_steps(1)
    rig.probe.wait_for_subscribers(rig.halt_pub, 1, TIMEOUT)
    rig.halt_pub.publish(String(data="joint limit margin"))
    end = rig.end_event()
    assert end["success"] == "false"
    assert end["reason"] == "halted: joint limit margin"


def test_realtime_mode_waits_for_its_first_plan_then_steps_at_the_control_rate_and_counts_missed_steps(
    start_node, make_rig
) -> None:
    from trajectory_msgs.msg import JointTrajectory

    from acorn_ros.messages import trajectory_message

    start_node("sim_bridge_node", {"mode": "realtime", "max_steps": 25, "resend_period": 0.1, **SMALL_IMAGE})
    rig = make_rig()
    plan_pub = rig.probe.node.create_publisher(JointTrajectory, topics.COMMAND_TRAJECTORY, STATE_QOS)
    rig.probe.wait_for_subscribers(plan_pub, 1, TIMEOUT)
    rig.reset()
    rig.probe.spin_for(1.0)
    assert len(rig.steps) >= 3 and {read_key_values(m)["step"] for m in rig.steps} == {"0"}  # re-sent, not stepped
    start_ns = ns_from_time(rig.steps[0].header.stamp)
    plan_pub.publish(trajectory_message(JOINT_NAMES, np.tile(command_limits().mean(axis=1), (5, 1)), start_ns))
    end = rig.end_event()
    assert end["reason"] == "step_limit" and end["steps"] == "25"
    assert int(end["missed_commands"]) == 20  # the plan covered steps 0..4; the others held its last point
    assert 15.0 < float(end["period_p50_ms"]) < 25.0  # 50 Hz


def test_invalid_parameter_stops_the_node_with_a_clear_message(ros_env, tmp_path) -> None:
    process = NodeProcess.start(
        "bad", node_command("sim_bridge_node", {"mode": "fast"}), env=ros_env, log_path=tmp_path / "bad.log"
    )
    assert process.popen.wait(TIMEOUT) == 2
    log = process.log_text()
    assert "parameter 'mode': 'fast' is not one of: lockstep, realtime" in log
    assert "Traceback" not in log


def test_sigint_stops_the_node_cleanly(start_node) -> None:
    process = start_node("sim_bridge_node", SMALL_IMAGE)
    process.signal_group(signal.SIGINT)
    assert process.popen.wait(TIMEOUT) == 0
    assert "Traceback" not in process.log_text()


# -- bad commands: one node for every class --------------------------------------------------


def _bad_commands() -> dict[str, tuple[Any, tuple[str, ...]]]:
    low = command_limits()[:, 0]
    start = np.array([0, -0.96, 1.16, 0, -0.3, 0, 0.5, 0, -0.96, 1.16, 0, -0.3, 0, 0.5])
    nan, inf, beyond = start.copy(), start.copy(), start.copy()
    nan[2] = math.nan
    inf[9] = math.inf
    beyond[1] = low[1] - 0.5
    return {
        "wrong_length": (start[:13], JOINT_NAMES[:13]),
        "nan": (nan, JOINT_NAMES),
        "inf": (inf, JOINT_NAMES),
        "beyond_joint_limits": (beyond, JOINT_NAMES),
        "wrong_joint_names": (start, tuple(reversed(JOINT_NAMES))),
    }


BAD_COMMANDS = _bad_commands()


@pytest.fixture(scope="module")
def bad_command_rig(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Rig, NodeProcess]]:
    lease = lease_domain()
    env = node_env(lease.domain_id)
    process = NodeProcess.start(
        "sim", node_command("sim_bridge_node", SMALL_IMAGE), env=env, log_path=tmp_path_factory.mktemp("sim") / "sim.log"
    )
    probe = Probe(lease.domain_id)
    try:
        assert process.wait_for_output("ready", READY_TIMEOUT_S), process.log_tail()
        yield Rig(probe), process
    finally:
        probe.close()
        process.stop()
        lease.release()


@pytest.mark.parametrize("kind", sorted(BAD_COMMANDS))
def test_bad_command_is_rejected_counted_and_the_last_valid_command_held(bad_command_rig, kind) -> None:
    rig, process = bad_command_rig
    rig.events.clear()
    rig.steps.clear()
    rig.joint_states.clear()
    episode_id, _seed = rig.reset()
    assert rig.probe.spin_until(lambda: bool(rig.joint_states) and bool(rig.steps), TIMEOUT)
    start_pose = joint_positions(rig.joint_states[-1])
    positions, names = BAD_COMMANDS[kind]
    rig.send(positions, rig.current_stamp(), names)
    # Lockstep still steps (with the held start pose), so the loop cannot stall on bad input.
    assert rig.probe.spin_until(lambda: rig.latest_step()["step"] == "1", TIMEOUT)
    assert rig.probe.spin_until(lambda: len(rig.joint_states) >= 2, TIMEOUT)
    np.testing.assert_allclose(joint_positions(rig.joint_states[-1])[:6], start_pose[:6], atol=0.05)
    rig.halt_pub.publish(String(data="test over"))
    end = rig.end_event(episode_id)
    assert end["rejected_commands"] == "1"
    assert process.returncode() is None, "node crashed on a bad command"
    assert "rejected command" in process.log_text()


def test_a_late_joiner_gets_the_last_episode_event(start_node, make_rig, make_probe) -> None:
    start_node("sim_bridge_node", {"seed": 2, **SMALL_IMAGE})
    rig = make_rig()
    rig.reset()
    rig.wait_for_steps(1)
    rig.probe.wait_for_subscribers(rig.halt_pub, 1, TIMEOUT)
    rig.halt_pub.publish(String(data="stop"))
    rig.end_event()
    late = make_probe()
    events: list[EpisodeEventMessage] = late.collect(EpisodeEventMessage, topics.EPISODE_EVENTS, EVENT_SUBSCRIBER_QOS)
    assert late.spin_until(lambda: bool(events), TIMEOUT), "transient-local event not delivered to a late joiner"
    assert len(events) == 1
    last = read_key_values(events[0])
    assert (last["event"], last["seed"], last["reason"]) == ("end", "2", "halted: stop")


def test_the_end_event_counts_the_messages_published_on_each_topic_in_the_episode(start_node, make_rig) -> None:
    start_node("sim_bridge_node", {"max_steps": 5, **SMALL_IMAGE})
    rig = make_rig()
    rig.reset()
    rig.wait_for_steps(1)
    assert rig.probe.spin_until(lambda: bool(rig.joint_states), TIMEOUT)
    hold = joint_positions(rig.joint_states[-1])
    for expected_step in range(1, 6):
        rig.send(hold, rig.current_stamp())
        if expected_step < 5:
            assert rig.probe.spin_until(lambda n=expected_step: rig.latest_step()["step"] == str(n), TIMEOUT)
    end = rig.end_event()
    prefix = topics.SENT_KEY_PREFIX
    # The reset observation and one per step at least (lockstep re-sends an unanswered observation).
    for topic in (topics.JOINT_STATES, topics.SIM_STEP, topics.EE_POSES, topics.CLOCK, topics.CAMERA_IMAGE):
        assert int(end[f"{prefix}{topic}"]) >= 6, topic
    sent = int(end[f"{prefix}{topics.JOINT_STATES}"])
    assert rig.probe.spin_until(lambda: len(rig.joint_states) == sent, TIMEOUT)  # what a reliable reader got


def test_realtime_executes_a_streamed_trajectory_point_per_step_and_refuses_a_bad_one_whole(
    start_node, make_rig
) -> None:
    from trajectory_msgs.msg import JointTrajectory

    from acorn_ros.messages import trajectory_message

    sim = start_node("sim_bridge_node", {"mode": "realtime", "max_steps": 60, **SMALL_IMAGE})
    rig = make_rig()
    probe = rig.probe
    executed: list[JointState] = probe.collect(JointState, topics.COMMAND, STATE_QOS)
    switches: list[ChunkSwitch] = probe.collect(ChunkSwitch, topics.CHUNK_SWITCH, STATE_QOS)
    plan_pub = probe.node.create_publisher(JointTrajectory, topics.COMMAND_TRAJECTORY, STATE_QOS)
    probe.wait_for_subscribers(plan_pub, 1, TIMEOUT)
    assert probe.spin_until(
        lambda: probe.node.count_publishers(topics.COMMAND) >= 1 and probe.node.count_publishers(topics.CHUNK_SWITCH) >= 1,
        TIMEOUT,
    )
    middle = command_limits().mean(axis=1)  # (14,)
    plan = middle + 0.001 * np.arange(60)[:, None]  # (60, 14): a distinct point per step
    rig.reset()
    rig.wait_for_steps(1)
    start_ns = ns_from_time(rig.steps[0].header.stamp)
    plan_pub.publish(trajectory_message(JOINT_NAMES, plan, start_ns))  # computed from step 0
    rig.wait_for_steps(10)
    bad = plan.copy()
    bad[5, 2] = math.nan
    plan_pub.publish(trajectory_message(JOINT_NAMES, bad, rig.current_stamp()))
    end = rig.end_event()
    assert probe.spin_until(lambda: len(executed) >= 60, TIMEOUT)

    steps = [(ns_from_time(m.header.stamp) - start_ns) // DT_NS for m in executed]
    assert steps == list(range(60))  # one executed command per step, stamped with its observation
    first = next(i for i, m in enumerate(executed) if np.array_equal(joint_positions(m), plan[i]))
    for step, message in enumerate(executed):  # before the plan landed: the start pose, held
        np.testing.assert_array_equal(joint_positions(message), plan[step] if step >= first else joint_positions(executed[0]))
    assert int(end["missed_commands"]) == first
    assert end["rejected_trajectories"] == "1" and end["chunk_switches"] == "1"
    assert float(end["switch_age_max_ms"]) == pytest.approx(first * 20.0)
    switch = read_key_values(switches[0])
    assert (switch["step"], switch["anchor_step"]) == (str(first), "0")
    assert "refused trajectory (rejected trajectories)" in sim.log_text() and "NaN/Inf" in sim.log_text()


def test_started_with_a_bare_environment_the_sim_renders_and_steps(start_node, make_rig, ros_domain) -> None:
    import os

    # What `ros2 run` hands a node on a headless machine: no MUJOCO_GL, no RMW, no DDS profile.
    bare = {"PATH": os.environ["PATH"], "HOME": os.environ.get("HOME", "/root"), "ROS_DOMAIN_ID": str(ros_domain)}
    sim = start_node("sim_bridge_node", {"seed": 0, **SMALL_IMAGE}, env=bare)
    rig = make_rig()
    images: list[Image] = rig.probe.collect(Image, topics.CAMERA_IMAGE, IMAGE_QOS)
    rig.reset()
    rig.wait_for_steps(1)
    assert rig.probe.spin_until(lambda: bool(rig.joint_states) and bool(images), TIMEOUT), sim.log_tail(40)
    rig.send(joint_positions(rig.joint_states[-1]), rig.current_stamp())
    assert rig.probe.spin_until(lambda: rig.latest_step()["step"] == "1", TIMEOUT), sim.log_tail(40)
    assert "Traceback" not in sim.log_text()


@pytest.mark.parametrize("executable", ["acorn_policy_node", "noise_injector_node", "safety_monitor_node"])
def test_every_other_node_started_with_a_bare_environment_becomes_ready(start_node, ros_domain, tmp_path, executable) -> None:
    import os

    bare = {"PATH": os.environ["PATH"], "HOME": os.environ.get("HOME", "/root"), "ROS_DOMAIN_ID": str(ros_domain)}
    params = {"bag_dir": str(tmp_path / "bags")} if executable == "safety_monitor_node" else {}
    node = start_node(executable, params, env=bare)  # fails the test unless it logs "ready"
    assert "Traceback" not in node.log_text()
