"""acorn_policy_node as a real process, fed by a fake sim in the test process over DDS.

The policy is a tiny random-weight ACT checkpoint (64x64 input, chunk 8, n_action_steps 4)
written to tmp_path, so inference takes milliseconds and the node starts in seconds.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rclpy")
torch = pytest.importorskip("torch")

from acorn_interfaces.msg import EpisodeEvent as EpisodeEventMessage  # noqa: E402
from acorn_interfaces.msg import PolicyStatus as PolicyStatusMessage  # noqa: E402
from acorn_interfaces.msg import SimStep as SimStepMessage  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Image, JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from acorn import interfaces, topics  # noqa: E402
from acorn.deploy.runner import LockstepRunner  # noqa: E402
from acorn.payloads import PolicyStatus, SimStep  # noqa: E402
from acorn.policy.checkpoint import load_policy, save_checkpoint  # noqa: E402
from acorn.policy.configuration_act import ACTConfig  # noqa: E402
from acorn.policy.modeling_act import ACTPolicy  # noqa: E402
from acorn.sim import JOINT_NAMES, Observation  # noqa: E402
from acorn_ros.messages import (  # noqa: E402
    DT_NS,
    image_message,
    joint_positions,
    joint_state_message,
    ns_from_time,
    payload_message,
    read_key_values,
    time_from_ns,
)
from acorn_ros.qos import CLOCK_QOS, EVENT_QOS, IMAGE_QOS, STATE_QOS  # noqa: E402
from ros_support import Probe  # noqa: E402

pytestmark = pytest.mark.ros
TIMEOUT = 15.0
SIZE = 64
START_NS = 100 * DT_NS


def tiny_checkpoint(folder: Path, chunk_size: int = 8, n_action_steps: int = 4) -> Path:
    config = ACTConfig(
        image_size=(SIZE, SIZE), chunk_size=chunk_size, n_action_steps=n_action_steps, dim_model=32, n_heads=2, dim_feedforward=64,
        n_encoder_layers=1, n_decoder_layers=1, n_vae_encoder_layers=1, latent_dim=8, name="tiny",
    )
    rng = np.random.default_rng(0)
    stats = {
        "observation.state": {"mean": np.zeros(14, np.float32), "std": np.ones(14, np.float32)},
        "action": {"mean": rng.normal(size=14).astype(np.float32) * 0.1, "std": np.full(14, 0.2, np.float32)},
        "observation.images.top": {"mean": np.full((3, 1, 1), 0.5, np.float32), "std": np.full((3, 1, 1), 0.25, np.float32)},
    }
    torch.manual_seed(0)
    return save_checkpoint(ACTPolicy(config, stats), folder)


def observation_inputs(step: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(step)
    image = rng.integers(0, 255, size=(SIZE, SIZE, 3), dtype=np.uint8)  # (H, W, 3)
    qpos = rng.normal(scale=0.1, size=14)  # (14,)
    return image, qpos


class FakeSim:
    """Publishes what sim_bridge_node would, and collects the policy node's outputs."""

    def __init__(self, probe: Probe) -> None:
        self.probe = probe
        self.actions: list[JointState] = []
        self.chunks: list[JointTrajectory] = []
        self.status: list[PolicyStatusMessage] = []
        subscriptions = [
            probe.node.create_subscription(JointState, topics.POLICY_ACTION, self.actions.append, STATE_QOS),
            probe.node.create_subscription(JointTrajectory, topics.POLICY_CHUNK, self.chunks.append, STATE_QOS),
            probe.node.create_subscription(PolicyStatusMessage, topics.POLICY_STATUS, self.status.append, STATE_QOS),
        ]
        # SIM_STEP's writer is announced first. Our publishers seeing the node's readers does not
        # mean the node's readers see our writers (discovery runs each way on its own), and a
        # SIM_STEP the node's reader dropped for an unknown writer comes again only at the next
        # heartbeat: if it came after the observation, the node would answer before SIM_STEP
        # gating is on. Endpoint announcements arrive in order, so the node's reader matches
        # SIM_STEP's writer before the joint state's (our guess at an earlier CI failure).
        self.step_pub = probe.node.create_publisher(SimStepMessage, topics.SIM_STEP, STATE_QOS)
        self.event_pub = probe.node.create_publisher(EpisodeEventMessage, topics.EPISODE_EVENTS, EVENT_QOS)
        self.joint_pub = probe.node.create_publisher(JointState, topics.JOINT_STATES, STATE_QOS)
        self.image_pub = probe.node.create_publisher(Image, topics.CAMERA_IMAGE, IMAGE_QOS)
        for publisher in (self.event_pub, self.joint_pub, self.image_pub, self.step_pub):
            probe.wait_for_subscribers(publisher, 1, TIMEOUT)
        # the node's writers must have matched our readers too (volatile: else early output is lost)
        for subscription in subscriptions:
            assert probe.spin_until(lambda s=subscription: s.get_publisher_count() >= 1, TIMEOUT), subscription.topic_name

    def start_episode(self, episode_id: int = 0, seed: int = 3) -> None:
        values = {"event": "start", "episode_id": episode_id, "seed": seed, "steps": 0, "max_reward": 0,
                  "success": False, "reason": ""}
        self.event_pub.publish(payload_message(interfaces.EPISODE_EVENT, values, START_NS))

    def publish_observation(self, step: int, *, image: Any = None, joints: Any = None, with_image: bool = True) -> int:
        stamp = START_NS + step * DT_NS
        pixels, qpos = observation_inputs(step)
        self._last = (joints or joint_state_message(JOINT_NAMES, qpos, stamp, velocities=np.zeros(14)),
                      (image or image_message(pixels, stamp)) if with_image else None)
        self.resend()
        return stamp

    def resend(self) -> None:
        self.joint_pub.publish(self._last[0])
        if self._last[1] is not None:
            self.image_pub.publish(self._last[1])

    def publish_sim_step(self, step: int, *, done: bool = False, image: bool = True) -> None:
        values = SimStep(episode_id=0, step=step, reward=0, success=False, done=done, image=image).values()
        self.step_pub.publish(payload_message(interfaces.SIM_STEP, values, START_NS + step * DT_NS))

    def answered(self) -> list[int]:
        """The stamps answered, in order, each once: a re-sent observation of the step last answered
        gets its action again (the first may have been lost), which must be the same action."""
        first: dict[int, JointState] = {}
        for action in self.actions:
            earlier = first.setdefault(ns_from_time(action.header.stamp), action)
            assert list(earlier.position) == list(action.position), "a repeated answer differs from the first"
        return list(first)

    def settle(self, quiet_s: float = 0.6) -> None:
        """Spin until no action has come for ``quiet_s``: the answers to the copies wait_action
        re-sent while the policy computed (a loaded machine takes longer than 0.25 s for a chunk)
        are all in."""
        deadline = time.monotonic() + TIMEOUT
        while time.monotonic() < deadline:
            count = len(self.actions)
            self.probe.spin_for(quiet_s)
            if len(self.actions) == count:
                return
        raise AssertionError(f"actions kept coming for {TIMEOUT} s")

    def wait_action(self, stamp: int) -> JointState:
        """Wait for the action answering ``stamp``; like sim_bridge_node in lockstep, re-send the
        observation every 0.25 s meanwhile (a best-effort image can be lost, notably the first
        ones while discovery settles)."""
        found = lambda: any(ns_from_time(a.header.stamp) == stamp for a in self.actions)  # noqa: E731
        for _ in range(int(TIMEOUT / 0.25)):
            if self.probe.spin_until(found, 0.25):
                return next(a for a in self.actions if ns_from_time(a.header.stamp) == stamp)
            self.resend()
        raise AssertionError(f"no action for stamp {stamp} within {TIMEOUT} s")


def expected_actions(checkpoint: Path, steps: int) -> np.ndarray:
    """The in-process runner's actions for the fake observations of steps 0..steps-1 (every frame given)."""
    runner = LockstepRunner(load_policy(checkpoint))
    runner.reset(seed=3)
    actions = []
    for step in range(steps):
        image, qpos = observation_inputs(step)
        observation = Observation(qpos=qpos, qvel=np.zeros(14), image=image, ee_positions=np.zeros((2, 3)),
                                  step=step, object_pose=np.zeros(7))
        actions.append(runner.step(observation, step).action)
    return np.stack(actions)  # (steps, 14)


@pytest.fixture
def checkpoint(tmp_path: Path) -> Path:
    return tiny_checkpoint(tmp_path / "tiny_act")


def test_lockstep_node_answers_each_observation_with_one_action_stamped_with_it(start_node, probe, checkpoint):
    start_node("acorn_policy_node", {"policy": str(checkpoint), "image_height": SIZE, "image_width": SIZE})
    sim = FakeSim(probe)
    sim.start_episode()
    stamps = []
    for step in range(6):
        stamps.append(sim.publish_observation(step))
        sim.wait_action(stamps[-1])
    probe.spin_for(0.3)  # anything extra would arrive now
    assert sim.answered() == stamps
    assert all(list(a.name) == list(JOINT_NAMES) and len(a.position) == 14 for a in sim.actions)
    # chunks at steps 0 and 4 (n_action_steps 4), 8 rows each, stamped with their anchor
    assert [ns_from_time(c.header.stamp) for c in sim.chunks] == [stamps[0], stamps[4]]
    assert all(len(c.points) == 8 for c in sim.chunks)
    status = read_key_values(sim.status[-1])
    assert set(PolicyStatus.keys()) <= set(status)
    assert PolicyStatus.parse(status).extra.keys() >= {"refused_images", "refused_joint_states", "waiting_steps"}
    assert status["queue_depth"] == "2" and status["stale_observations"] == "0"


def test_lockstep_node_actions_equal_the_in_process_runner(start_node, probe, checkpoint):
    start_node("acorn_policy_node", {"policy": str(checkpoint), "image_height": SIZE, "image_width": SIZE})
    sim = FakeSim(probe)
    sim.start_episode()
    received = []
    for step in range(5):
        received.append(joint_positions(sim.wait_action(sim.publish_observation(step))))
    np.testing.assert_allclose(np.stack(received), expected_actions(checkpoint, 5), rtol=0, atol=1e-6)


def test_lockstep_node_needs_a_frame_only_where_it_replans(start_node, probe, checkpoint):
    # The sim renders only the frames of steps 0, 4, 8 (image_period = n_action_steps = 4): the
    # other steps are answered from their joint state alone, with the same actions as when
    # every frame comes.
    start_node("acorn_policy_node", {"policy": str(checkpoint), "image_height": SIZE, "image_width": SIZE})
    sim = FakeSim(probe)
    sim.start_episode()
    received = []
    for step in range(9):
        stamp = sim.publish_observation(step, with_image=step % 4 == 0)
        sim.publish_sim_step(step, image=step % 4 == 0)
        received.append(joint_positions(sim.wait_action(stamp)))
    np.testing.assert_allclose(np.stack(received), expected_actions(checkpoint, 9), rtol=0, atol=1e-6)
    probe.spin_for(0.3)  # the chunk and anything extra would arrive now
    assert [ns_from_time(c.header.stamp) for c in sim.chunks] == [START_NS, START_NS + 4 * DT_NS, START_NS + 8 * DT_NS]
    assert len(sim.answered()) == 9  # each step answered (a repeated answer is the same action)


def test_a_re_sent_observation_brings_the_answer_to_a_reader_that_matched_after_it(start_node, probe, checkpoint):
    # As the noise node whose subscription matched the policy's writer only after the first
    # action went out (volatile: lost for it): the sim's re-send must get it the action.
    start_node("acorn_policy_node", {"policy": str(checkpoint), "image_height": SIZE, "image_width": SIZE})
    sim = FakeSim(probe)
    sim.start_episode()
    for step in range(2):  # step 0 computes a chunk, step 1 is answered from the plan
        stamp = sim.publish_observation(step)
        first = sim.wait_action(stamp)
        sim.settle()  # the answers to wait_action's own re-sends are out before the late reader comes
        late: list[JointState] = []
        reader = probe.node.create_subscription(JointState, topics.POLICY_ACTION, late.append, STATE_QOS)
        assert probe.spin_until(lambda r=reader: r.get_publisher_count() >= 1, TIMEOUT)
        probe.spin_for(0.3)
        assert late == []  # the answer went out before this reader was there
        sim.resend()  # as the sim does after resend_period
        assert probe.spin_until(lambda got=late: bool(got), TIMEOUT), f"no answer to the re-sent step {step}"
        assert ns_from_time(late[0].header.stamp) == stamp and list(late[0].position) == list(first.position)
        probe.node.destroy_subscription(reader)
    assert sim.answered() == [START_NS, START_NS + DT_NS]


def test_a_step_that_needs_a_chunk_but_gets_no_frame_is_an_error_naming_image_period(start_node, probe, checkpoint):
    node = start_node("acorn_policy_node", {"policy": str(checkpoint), "image_height": SIZE, "image_width": SIZE})
    sim = FakeSim(probe)
    sim.start_episode()
    for step in range(4):
        sim.publish_sim_step(step)
        sim.wait_action(sim.publish_observation(step))
    sim.publish_sim_step(4, image=False)  # step 4 replans (n_action_steps 4), but no frame comes
    sim.publish_observation(4, with_image=False)
    assert node.wait_for_output("needs a new chunk", TIMEOUT), node.log_tail()
    assert "image_period" in node.log_text() and "every 4 steps" in node.log_text()
    assert len(sim.answered()) == 4 and "Traceback" not in node.log_text()


def test_wrong_image_size_and_joint_state_length_are_refused_with_a_log_line(start_node, probe, checkpoint):
    node = start_node("acorn_policy_node", {"policy": str(checkpoint), "image_height": SIZE, "image_width": SIZE})
    sim = FakeSim(probe)
    sim.start_episode()
    stamp = START_NS
    small = image_message(np.zeros((32, 32, 3), np.uint8), stamp)
    short = joint_state_message(JOINT_NAMES[:13], np.zeros(13), stamp + DT_NS)

    def refused(what: str, send) -> bool:  # type: ignore[no-untyped-def]
        for _ in range(int(TIMEOUT / 0.25)):  # re-sent like the sim does: a best-effort image can be lost
            send()
            if node.wait_for_output(what, 0.25):
                return True
        return False

    assert refused("refused image", lambda: sim.publish_observation(0, image=small)), node.log_tail()
    assert "is 32x32, expected 64x64" in node.log_text()
    assert refused("refused joint state", lambda: sim.publish_observation(1, joints=short)), node.log_tail()
    # nothing was answered, and the node still works
    sim.wait_action(sim.publish_observation(2))
    assert sim.answered() == [stamp + 2 * DT_NS]
    assert "Traceback" not in node.log_text()


def test_terminal_observation_is_not_answered_whatever_the_arrival_order(start_node, probe, checkpoint):
    start_node("acorn_policy_node", {"policy": str(checkpoint), "image_height": SIZE, "image_width": SIZE})
    sim = FakeSim(probe)
    sim.start_episode()
    sim_step = lambda step, done: sim.step_pub.publish(payload_message(  # noqa: E731
        interfaces.SIM_STEP, SimStep(episode_id=0, step=step, reward=0, success=False, done=done).values(),
        START_NS + step * DT_NS))
    sim_step(0, False)
    sim.wait_action(sim.publish_observation(0))
    stamp = sim.publish_observation(1)  # SIM_STEP after the observation: held until it comes
    probe.spin_for(0.3)
    assert len(sim.answered()) == 1
    sim_step(1, False)
    sim.wait_action(stamp)
    sim.publish_observation(2)
    sim_step(2, True)  # terminal
    probe.spin_for(0.5)
    assert sim.answered() == [START_NS, stamp]


@pytest.mark.slow
def test_observation_before_the_episode_start_is_answered_once_the_start_arrives(start_node, probe, checkpoint):
    start_node("acorn_policy_node", {"policy": str(checkpoint), "image_height": SIZE, "image_width": SIZE})
    sim = FakeSim(probe)
    stamp = sim.publish_observation(0)
    probe.spin_for(0.5)
    assert sim.actions == []
    sim.start_episode()
    sim.wait_action(stamp)


@pytest.mark.slow
def test_realtime_node_keeps_answering_at_50_hz_once_the_first_chunk_landed(start_node, probe, tmp_path):
    # chunks of 50 (1 s of actions): an inference has a second to land, even on a loaded machine
    checkpoint = tiny_checkpoint(tmp_path / "tiny_act_50", chunk_size=50, n_action_steps=50)
    start_node("acorn_policy_node", {"policy": str(checkpoint), "image_height": SIZE, "image_width": SIZE,
                                     "mode": "realtime", "initial_latency": 0.05})
    sim = FakeSim(probe)
    sim.start_episode()
    stamps = []
    for step in range(40):  # 0.8 s of 50 Hz observations
        stamps.append(sim.publish_observation(step))
        probe.spin_for(0.02)
    probe.spin_for(0.3)
    answered = [ns_from_time(a.header.stamp) for a in sim.actions]
    assert answered, "no action in 0.8 s"
    first = stamps.index(answered[0])
    assert answered == stamps[first:]  # no gap after the first chunk, one action per observation
    status = read_key_values(sim.status[-1])
    assert float(status["inference_latency_ms"]) > 0.0


def test_a_realtime_step_no_plan_covers_gets_the_last_action_again_and_is_counted(start_node, probe, tmp_path):
    # One chunk of 5 (steps 0-4) and no camera frame after it, so no next chunk: steps 5-7 have
    # no plan. The sim holds its last command on such a step; the record holds the last action.
    checkpoint = tiny_checkpoint(tmp_path / "tiny_act_5", chunk_size=5, n_action_steps=5)
    start_node("acorn_policy_node", {"policy": str(checkpoint), "image_height": SIZE, "image_width": SIZE,
                                     "mode": "realtime"})
    sim = FakeSim(probe)
    sim.start_episode()
    sim.wait_action(sim.publish_observation(0))
    assert probe.spin_until(lambda: bool(sim.status), TIMEOUT)
    waiting_before = int(read_key_values(sim.status[-1])["waiting_steps"])  # step 0 waited for the first chunk
    stamps = [sim.publish_observation(step, with_image=False) for step in range(1, 8)]
    assert probe.spin_until(lambda: len(sim.actions) >= 8, TIMEOUT), [ns_from_time(a.header.stamp) for a in sim.actions]
    by_stamp = {ns_from_time(a.header.stamp): np.asarray(a.position) for a in sim.actions}
    assert sorted(by_stamp) == [START_NS, *stamps]  # every step answered once
    last_planned = by_stamp[stamps[3]]  # step 4, the chunk's last row
    for stamp in stamps[4:]:
        np.testing.assert_array_equal(by_stamp[stamp], last_planned)
    assert probe.spin_until(
        lambda: read_key_values(sim.status[-1]).get("waiting_steps") == str(waiting_before + 3), TIMEOUT)


def test_realtime_node_does_not_act_on_an_observation_older_than_the_limit(start_node, probe, checkpoint):
    node = start_node("acorn_policy_node", {"policy": str(checkpoint), "image_height": SIZE, "image_width": SIZE,
                                            "mode": "realtime", "max_observation_age": 0.05})
    sim = FakeSim(probe)
    clock_pub = probe.node.create_publisher(Clock, topics.CLOCK, CLOCK_QOS)
    probe.wait_for_subscribers(clock_pub, 1, TIMEOUT)
    sim.start_episode()
    # sim time is 0.2 s ahead. The clock and the image are best effort, and our writers matching
    # the node's readers does not mean the node's readers match ours yet: send both again until
    # the node has judged the observation (this failed once under load; a lost first frame or clock
    # is our guess).
    ahead = Clock(clock=time_from_ns(START_NS + 10 * DT_NS))
    for _ in range(3):
        clock_pub.publish(ahead)
        probe.spin_for(0.1)
    sim.publish_observation(0)
    deadline = time.monotonic() + TIMEOUT
    while "not acting on the observation of step 0" not in node.log_text() and time.monotonic() < deadline:
        clock_pub.publish(ahead)
        probe.spin_for(0.1)
        sim.resend()
        probe.spin_for(0.15)
    assert "not acting on the observation of step 0" in node.log_text(), node.log_tail()
    assert probe.spin_until(lambda: any(read_key_values(s)["stale_observations"] == "1" for s in sim.status), TIMEOUT)
    assert sim.actions == []


def test_package_config_file_sets_exactly_the_declared_parameters_with_their_types():
    import yaml

    from acorn_ros.acorn_policy_node import NODE_NAME, PARAMETERS

    config = Path(__file__).resolve().parents[2] / "ros_ws/src/acorn_ros/config/acorn_policy_node.yaml"
    values = yaml.safe_load(config.read_text())[f"/**/{NODE_NAME}"]["ros__parameters"]
    declared = {spec.name: spec.default for spec in PARAMETERS}
    assert values.keys() == declared.keys()
    assert {name: type(value) for name, value in values.items()} == {n: type(v) for n, v in declared.items()}
    assert values == declared  # the file documents the defaults
