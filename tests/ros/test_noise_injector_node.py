"""noise_injector_node as a real process; the test plays the sim (steps, episode events) and the policy."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("rclpy")

from acorn_interfaces.msg import EpisodeEvent as EpisodeEventMessage  # noqa: E402
from acorn_interfaces.msg import NoiseEvent  # noqa: E402
from acorn_interfaces.msg import SimStep as SimStepMessage  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from acorn import interfaces, topics  # noqa: E402
from acorn.deploy.noise_stage import PARAMETERS as NOISE_PARAMETERS  # noqa: E402
from acorn.launcher.processes import NodeProcess  # noqa: E402
from acorn.noise import NoiseSpec, perturb  # noqa: E402
from acorn.payloads import SimStep  # noqa: E402
from acorn.sim import JOINT_NAMES  # noqa: E402
from acorn_ros.messages import (  # noqa: E402
    DT_NS,
    joint_positions,
    joint_state_message,
    ns_from_time,
    payload_message,
    read_key_values,
)
from acorn_ros.qos import EVENT_QOS, STATE_QOS  # noqa: E402
from ros_support import Probe, node_command  # noqa: E402

pytestmark = pytest.mark.ros
TIMEOUT = 15.0
ACTION = np.array([0.1, -0.9, 1.1, 0.05, -0.3, 0.2, 0.8, -0.1, -0.9, 1.1, -0.05, -0.3, -0.2, 0.6])


class FakeSimAndPolicy:
    """Publishes what the noise node listens to and collects what it says."""

    def __init__(self, probe: Probe) -> None:
        self.probe = probe
        node = probe.node
        self.events = node.create_publisher(EpisodeEventMessage, topics.EPISODE_EVENTS, EVENT_QOS)
        self.steps = node.create_publisher(SimStepMessage, topics.SIM_STEP, STATE_QOS)
        self.actions = node.create_publisher(JointState, topics.POLICY_ACTION, STATE_QOS)
        self.commands: list[JointState] = probe.collect(JointState, topics.COMMAND, STATE_QOS)
        self.noise: list[NoiseEvent] = probe.collect(NoiseEvent, topics.NOISE_EVENT, STATE_QOS)
        for publisher in (self.events, self.steps, self.actions):
            probe.wait_for_subscribers(publisher, 1, TIMEOUT)

    def start_episode(self, episode_id: int, seed: int, stamp: int) -> None:
        values = {"event": "start", "episode_id": episode_id, "seed": seed, "steps": 0,
                  "max_reward": 0, "success": False, "reason": ""}
        self.events.publish(payload_message(interfaces.EPISODE_EVENT, values, stamp))

    def sim_step(self, episode_id: int, step: int, stamp: int) -> None:
        values = SimStep(episode_id=episode_id, step=step, reward=0, success=False, done=False).values()
        self.steps.publish(payload_message(interfaces.SIM_STEP, values, stamp))

    def act(self, stamp: int, action: np.ndarray = ACTION) -> None:
        self.actions.publish(joint_state_message(JOINT_NAMES, action, stamp))

    def wait_for_commands(self, count: int) -> None:
        assert self.probe.spin_until(lambda: len(self.commands) >= count and len(self.noise) >= count, TIMEOUT), (
            f"got {len(self.commands)} commands, {len(self.noise)} noise events, expected {count}"
        )


def run_episode(rig: FakeSimAndPolicy, episode_id: int, seed: int, first_tick: int, steps: int) -> None:
    rig.start_episode(episode_id, seed, first_tick * DT_NS)
    for step in range(steps):
        stamp = (first_tick + step) * DT_NS
        rig.sim_step(episode_id, step, stamp)
        rig.act(stamp)


#: The parameters rclpy declares on every node, beside the node's own.
RCLPY_PARAMETERS = ("start_type_description_service", "use_sim_time")


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"preset": "medium"}, "'medium' is not one of: none, light, normal, heavy, custom"),
        ({"preset": "custom", "p": 1.5, "sigma": 0.1}, "parameter 'p': 1.5 must be [0.0, 1.0]"),
        ({"presett": "heavy"},
         "noise_injector_node has no parameter 'presett' (misspelled?); its parameters: "
         + ", ".join(sorted([*(spec.name for spec in NOISE_PARAMETERS), *RCLPY_PARAMETERS]))),
    ],
    ids=["unknown_preset", "p_above_one", "misspelled_name"],
)
def test_invalid_noise_parameters_stop_the_node_at_start_up(ros_env, tmp_path, params, message) -> None:
    process = NodeProcess.start(
        "noise", node_command("noise_injector_node", params), env=ros_env, log_path=tmp_path / "noise.log"
    )
    assert process.popen.wait(TIMEOUT) == 2
    log = process.log_text()
    assert message in log
    assert "Traceback" not in log


@pytest.mark.parametrize(
    ("preset", "p", "sigma", "message"),
    [
        ("heavy", 0.2, -1.0, "p and sigma apply only to preset 'custom'"),
        ("custom", -1.0, 0.1, "preset 'custom' needs both parameters p and sigma"),
    ],
)
def test_inconsistent_noise_parameters_are_refused(preset, p, sigma, message) -> None:
    from acorn.errors import ConfigError
    from acorn_ros.noise_injector_node import noise_spec_from_parameters

    with pytest.raises(ConfigError, match=message):
        noise_spec_from_parameters(preset, p, sigma)


@pytest.mark.parametrize(("value", "refused"), [(-0.5, True), (float("nan"), True), (-1.0, False), (0.0, False), (3.0, False)])
def test_sigma_validator_refuses_negative_and_nan_but_accepts_unset(value, refused) -> None:
    from acorn_ros.noise_injector_node import PARAMETERS

    validate = next(spec.validate for spec in PARAMETERS if spec.name == "sigma")
    assert (validate(value) is not None) == refused


def test_commands_carry_the_action_stamp_and_the_perturbation_of_perturb(start_node, make_probe) -> None:
    start_node("noise_injector_node", {"preset": "heavy"})
    rig = FakeSimAndPolicy(make_probe())
    run_episode(rig, episode_id=0, seed=11, first_tick=5, steps=20)
    rig.wait_for_commands(20)
    spec = NoiseSpec.parse("heavy")
    for command, event in zip(rig.commands, rig.noise, strict=False):
        stamp = ns_from_time(command.header.stamp)
        step = stamp // DT_NS - 5
        expected, expected_event = perturb(ACTION, spec, seed=11, step=step)
        np.testing.assert_array_equal(joint_positions(command), expected)
        values = read_key_values(event)
        assert ns_from_time(event.header.stamp) == stamp
        assert values["step"] == str(step) and values["episode_id"] == "0" and values["preset"] == "heavy"
        assert values["activated"] == ("true" if expected_event.activated else "false")
        assert float(values["beta"]) == expected_event.beta
    assert any(read_key_values(e)["activated"] == "true" for e in rig.noise)  # heavy fires ~30%


def test_an_action_that_arrives_before_its_sim_step_waits_and_uses_its_step_index(start_node, make_probe) -> None:
    start_node("noise_injector_node", {"preset": "custom", "p": 1.0, "sigma": 0.1})
    rig = FakeSimAndPolicy(make_probe())
    rig.start_episode(3, 42, 100 * DT_NS)
    rig.act(107 * DT_NS)  # nothing tells the node yet which step this stamp is
    rig.probe.spin_for(0.3)
    assert rig.commands == []
    rig.sim_step(3, 7, 107 * DT_NS)
    rig.wait_for_commands(1)
    expected, _ = perturb(ACTION, NoiseSpec.custom(1.0, 0.1), seed=42, step=7)
    np.testing.assert_array_equal(joint_positions(rig.commands[0]), expected)


def test_the_same_seed_gives_the_same_perturbations_in_a_later_episode(start_node, make_probe) -> None:
    start_node("noise_injector_node", {"preset": "normal"})
    rig = FakeSimAndPolicy(make_probe())
    run_episode(rig, episode_id=0, seed=5, first_tick=1, steps=15)
    run_episode(rig, episode_id=1, seed=5, first_tick=40, steps=15)
    run_episode(rig, episode_id=2, seed=6, first_tick=80, steps=15)
    rig.wait_for_commands(45)
    by_episode: dict[str, list[str]] = {}
    for event in rig.noise:
        values = read_key_values(event)
        by_episode.setdefault(values["episode_id"], []).append(values["beta"])
    assert by_episode["0"] == by_episode["1"]
    assert by_episode["0"] != by_episode["2"]


def test_a_repeated_action_or_observation_repeats_the_same_command_with_one_noise_event(start_node, make_probe) -> None:
    start_node("noise_injector_node", {"preset": "custom", "p": 1.0, "sigma": 0.1})
    rig = FakeSimAndPolicy(make_probe())
    rig.start_episode(0, 1, DT_NS)
    rig.sim_step(0, 0, DT_NS)
    rig.act(DT_NS)
    rig.wait_for_commands(1)
    rig.act(DT_NS)  # the policy answered a re-sent observation a second time
    rig.sim_step(0, 0, DT_NS)  # the sim re-sent the observation: the first command may be lost
    assert rig.probe.spin_until(lambda: len(rig.commands) >= 3, TIMEOUT)
    rig.probe.spin_for(0.2)
    first = joint_positions(rig.commands[0])
    assert all(np.array_equal(joint_positions(c), first) for c in rig.commands)  # never re-drawn
    assert len(rig.noise) == 1


def test_realtime_perturbs_every_point_of_a_plan_with_the_noise_of_its_own_step(start_node, make_probe) -> None:
    from trajectory_msgs.msg import JointTrajectory

    from acorn_ros.messages import trajectory_contents, trajectory_message

    start_node("noise_injector_node", {"preset": "heavy", "mode": "realtime"})
    probe = make_probe()
    node = probe.node
    events = node.create_publisher(EpisodeEventMessage, topics.EPISODE_EVENTS, EVENT_QOS)
    steps = node.create_publisher(SimStepMessage, topics.SIM_STEP, STATE_QOS)
    plans = node.create_publisher(JointTrajectory, topics.POLICY_TRAJECTORY, STATE_QOS)
    noised: list[JointTrajectory] = probe.collect(JointTrajectory, topics.COMMAND_TRAJECTORY, STATE_QOS)
    noise: list[NoiseEvent] = probe.collect(NoiseEvent, topics.NOISE_EVENT, STATE_QOS)
    for publisher in (events, steps, plans):
        probe.wait_for_subscribers(publisher, 1, TIMEOUT)
    rig = FakeSimAndPolicy.__new__(FakeSimAndPolicy)  # only its message builders
    rig.events, rig.steps = events, steps
    rig.start_episode(0, 11, 5 * DT_NS)
    points = ACTION + 0.01 * np.arange(30)[:, None]  # (30, 14) for steps 4..33
    plans.publish(trajectory_message(JOINT_NAMES, points, 9 * DT_NS))  # before its SIM_STEP: waits for it
    for step in range(5):
        rig.sim_step(0, step, (5 + step) * DT_NS)
    assert probe.spin_until(lambda: noised and len(noise) >= 5, TIMEOUT)
    names, rows, times_ns = trajectory_contents(noised[0])
    assert ns_from_time(noised[0].header.stamp) == 9 * DT_NS and names == list(JOINT_NAMES)
    assert times_ns == [k * DT_NS for k in range(30)]
    spec = NoiseSpec.parse("heavy")
    for k, row in enumerate(rows):
        np.testing.assert_array_equal(row, perturb(points[k], spec, seed=11, step=4 + k)[0])  # lockstep's noise
    assert any(not np.array_equal(row, points[k]) for k, row in enumerate(rows))  # heavy fired somewhere
    assert sorted(int(read_key_values(e)["step"]) for e in noise) == list(range(5))  # one event per sim step
