"""safety_monitor_node (and `acorn watch`) as real processes, fed by a fake stack over DDS."""

from __future__ import annotations

import math
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")

from acorn_interfaces.msg import EpisodeEvent as EpisodeEventMessage  # noqa: E402
from acorn_interfaces.msg import NoiseEvent, SafetyTerms  # noqa: E402
from acorn_interfaces.msg import PolicyStatus as PolicyStatusMessage  # noqa: E402
from acorn_interfaces.msg import RecorderStatus as RecorderStatusMessage  # noqa: E402
from acorn_interfaces.msg import SimStep as SimStepMessage  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import PoseArray  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Image, JointState  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from acorn import (
    interfaces,  # noqa: E402
    topics,  # noqa: E402
)
from acorn.bag import BagReader  # noqa: E402
from acorn.data.references import TrainingReferences  # noqa: E402
from acorn.deploy.monitoring import safety_fields, tdl_fields  # noqa: E402
from acorn.payloads import PolicyStatus, RecorderStatus  # noqa: E402
from acorn.safety.monitor import OnlineSafetyMonitor  # noqa: E402
from acorn.sim import JOINT_NAMES  # noqa: E402
from acorn_ros.messages import (  # noqa: E402
    DT_NS,
    image_message,
    joint_state_message,
    ns_from_time,
    payload_message,
    pose_array_message,
    read_key_values,
    time_from_ns,
)
from acorn_ros.qos import EVENT_QOS, IMAGE_QOS, RECORDER_STATUS_QOS, SAFETY_QOS, STATE_QOS  # noqa: E402
from ros_support import Probe  # noqa: E402

pytestmark = pytest.mark.ros
TIMEOUT = 15.0
START_NS = 50 * DT_NS
FAST = {"diagnostics_period": 0.1, "close_grace": 0.2}


def step_inputs(step: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(1000 + step)
    return rng.normal(scale=0.3, size=14), rng.uniform(-0.3, 0.3, size=(2, 3))  # (14,), (2, 3) [m]


@pytest.fixture
def references_file(tmp_path: Path) -> Path:
    rng = np.random.default_rng(7)
    actions = [rng.normal(scale=0.3, size=(20, 14)) for _ in range(3)]
    ee = [rng.uniform(-0.3, 0.3, size=(20, 6)) for _ in range(3)]
    return TrainingReferences.from_episodes(actions, ee).save(tmp_path / "references.safetensors")


class FakeStack:
    """Publishes what the sim, policy and noise nodes would; collects the monitor's outputs."""

    def __init__(self, probe: Probe, *, images: bool = False, recording: bool = False, until_ready: bool = True) -> None:
        self.probe = probe
        self.recording = recording
        self.safety: list[SafetyTerms] = []
        # Transient local like the monitor's writer: a step message published before the writer has
        # matched this reader (discovery completes per side) is still delivered.
        safety_subscription = probe.node.create_subscription(SafetyTerms, topics.SAFETY, self.safety.append,
                                                             SAFETY_QOS)
        self.diagnostics: list[DiagnosticArray] = probe.collect(DiagnosticArray, topics.DIAGNOSTICS, 10)
        self.halts: list[String] = probe.collect(String, topics.HALT, STATE_QOS)
        self.event_pub = probe.node.create_publisher(EpisodeEventMessage, topics.EPISODE_EVENTS, EVENT_QOS)
        self.action_pub = probe.node.create_publisher(JointState, topics.POLICY_ACTION, STATE_QOS)
        self.ee_pub = probe.node.create_publisher(PoseArray, topics.EE_POSES, STATE_QOS)
        self.status_pub = probe.node.create_publisher(PolicyStatusMessage, topics.POLICY_STATUS, STATE_QOS)
        self.joint_pub = probe.node.create_publisher(JointState, topics.JOINT_STATES, STATE_QOS)
        self.clock_pub = probe.node.create_publisher(Clock, topics.CLOCK, STATE_QOS)
        self.image_pub = probe.node.create_publisher(Image, topics.CAMERA_IMAGE, IMAGE_QOS) if images else None
        self.published: dict[str, list[bytes]] = {}
        # What a raw subscriber receives: the DDS payload the monitor must record untouched
        # (rclpy's serialize_message may append padding, so the published side is not the
        # reference).
        self.received: dict[str, list[bytes]] = {}
        if recording:
            for topic, message_type, qos in ((topics.POLICY_ACTION, JointState, STATE_QOS),
                                             (topics.EE_POSES, PoseArray, STATE_QOS),
                                             (topics.JOINT_STATES, JointState, STATE_QOS),
                                             (topics.CLOCK, Clock, STATE_QOS),
                                             (topics.POLICY_STATUS, PolicyStatusMessage, STATE_QOS),
                                             (topics.EPISODE_EVENTS, EpisodeEventMessage, EVENT_QOS)):
                self.received[topic] = []
                probe.node.create_subscription(message_type, topic, self.received[topic].append, qos, raw=True)
        publishers = [self.event_pub, self.action_pub, self.ee_pub, self.status_pub]
        if recording:  # a monitor that does not record subscribes only to what it computes from
            publishers += [self.joint_pub, self.clock_pub] + ([self.image_pub] if images else [])
        for publisher in publishers:
            probe.wait_for_subscribers(publisher, 1, TIMEOUT)
        # and the monitor's SAFETY writer must have matched our reader (volatile: else step 0 is lost)
        assert probe.spin_until(lambda: safety_subscription.get_publisher_count() >= 1, TIMEOUT)
        if recording and until_ready:
            self.wait_recorder_ready()

    def wait_recorder_ready(self) -> None:
        """Publish every other recorded topic and wait for the monitor's ``ready``, as the launcher
        does: only then have the monitor's readers matched our writers (discovery completes per side,
        and a volatile message sent before the reader's side matched is lost)."""
        received = self.probe.collect(RecorderStatusMessage, topics.RECORDER_STATUS, RECORDER_STATUS_QOS)
        self.others = [self.probe.node.create_publisher(kind, topic, qos) for kind, topic, qos in (
            (Image, topics.CAMERA_IMAGE, IMAGE_QOS), (SimStepMessage, topics.SIM_STEP, STATE_QOS),
            (JointTrajectory, topics.POLICY_CHUNK, STATE_QOS), (JointTrajectory, topics.POLICY_TRAJECTORY, STATE_QOS),
            (JointState, topics.COMMAND, STATE_QOS), (NoiseEvent, topics.NOISE_EVENT, STATE_QOS))
            if not (topic == topics.CAMERA_IMAGE and self.image_pub)]
        ready = lambda: any(read_key_values(m).get("state") == "ready" for m in received)  # noqa: E731
        assert self.probe.spin_until(ready, TIMEOUT), "the monitor never said its recording is ready"

    def _publish(self, publisher, topic: str, message) -> None:  # type: ignore[no-untyped-def]
        publisher.publish(message)
        self.published.setdefault(topic, []).append(serialize_message(message))

    def event(self, event: str, episode_id: int = 0, seed: int = 11, stamp: int = START_NS, **extra: object) -> None:
        values = {"event": event, "episode_id": episode_id, "seed": seed, "steps": extra.get("steps", 0),
                  "max_reward": 0, "success": extra.get("success", False), "reason": extra.get("reason", "")}
        self._publish(self.event_pub, topics.EPISODE_EVENTS, payload_message(interfaces.EPISODE_EVENT, values, stamp))

    def step(self, step: int, *, start: int = START_NS) -> int:
        stamp = start + step * DT_NS
        action, ee = step_inputs(step)
        self._publish(self.clock_pub, topics.CLOCK, Clock(clock=time_from_ns(stamp)))
        self._publish(self.joint_pub, topics.JOINT_STATES, joint_state_message(JOINT_NAMES, action * 0.9, stamp))
        self._publish(self.ee_pub, topics.EE_POSES, pose_array_message(ee, stamp))
        if self.image_pub is not None:
            pixels = np.full((48, 64, 3), step % 255, dtype=np.uint8)
            self._publish(self.image_pub, topics.CAMERA_IMAGE, image_message(pixels, stamp))
        status = PolicyStatus(inference_latency_ms=12.5, observation_age_ms=0.0, queue_depth=3, stale_observations=0,
                              episode_id=0, step=step).values()
        self._publish(self.status_pub, topics.POLICY_STATUS,
                      payload_message(interfaces.POLICY_STATUS, status, stamp))
        self._publish(self.action_pub, topics.POLICY_ACTION, joint_state_message(JOINT_NAMES, action, stamp))
        return stamp

    def wait_safety(self, count: int) -> list[dict[str, object]]:
        """The fields of the first ``count`` (at least) SafetyTerms messages."""
        assert self.probe.spin_until(lambda: len(self.safety) >= count, TIMEOUT), f"{len(self.safety)} SAFETY messages"
        return [{name: getattr(message, name) for name in safety_fields()} for message in self.safety]


def run_steps(stack: FakeStack, steps: int) -> list[int]:
    stamps = []
    for step in range(steps):
        stamps.append(stack.step(step))
        if step == 0 and not stack.recording:
            # Without the recorder's ready there is no telling when the monitor's readers have
            # matched ours: step 0 is sent again until it is answered (a repeat is dropped as stale).
            for _ in range(int(TIMEOUT)):
                if stack.probe.spin_until(lambda: len(stack.safety) >= 1, 1.0):
                    break
                stack.step(0)
        stack.wait_safety(step + 1)
    return stamps


def test_monitor_publishes_per_step_terms_equal_to_the_offline_monitor(start_node, probe, references_file):
    start_node("safety_monitor_node", {"references": str(references_file), "record": False, **FAST})
    stack = FakeStack(probe)
    stack.event("start")
    stamps = run_steps(stack, 6)
    offline = OnlineSafetyMonitor(TrainingReferences.load(references_file))
    for step, (message, values) in enumerate(zip(stack.safety, stack.wait_safety(6), strict=False)):
        assert ns_from_time(message.header.stamp) == stamps[step]
        action, ee = step_inputs(step)
        terms = offline.step(action, ee, step)
        assert values["step"] == step and values["action_signal"] == "policy" and values["level"] == SafetyTerms.OK
        assert values["am_j_step"] == terms.am_j_step and values["am_e_step"] == terms.am_e_step
        assert values["am_j_mean"] == terms.am_j_mean and values["chunk_jump"] == terms.jump
        tdl = tdl_fields(terms.outside)
        assert [values[name] for name in tdl] == list(tdl.values())
        assert list(values["tdl_outside"]) == [JOINT_NAMES[i] for i in np.flatnonzero(terms.outside)]
        # the newest POLICY_STATUS: at step 0 it may still be on its way
        assert values["inference_latency_ms"] == 12.5 or (step == 0 and math.isnan(values["inference_latency_ms"]))


@pytest.mark.slow
def test_without_references_terms_are_nan_and_the_node_says_so(start_node, probe):
    node = start_node("safety_monitor_node", {"record": False, **FAST})
    assert "UNAVAILABLE" in node.log_text()
    stack = FakeStack(probe)
    stack.event("start")
    values = run_steps(stack, 2) and stack.wait_safety(2)
    assert math.isnan(values[1]["am_j_step"]) and math.isnan(values[1]["am_e_mean"])
    assert values[1]["chunk_jump"] > 0.0


def test_diagnostics_go_stale_when_inputs_stop(start_node, probe):
    start_node("safety_monitor_node", {"record": False, "stale_timeout": 0.4, **FAST})
    stack = FakeStack(probe)
    stack.event("start")
    run_steps(stack, 3)
    level_of = lambda message: message.status[0].level  # noqa: E731
    assert probe.spin_until(lambda: any(level_of(m) == DiagnosticStatus.OK for m in stack.diagnostics), TIMEOUT)
    seen = len(stack.diagnostics)
    assert probe.spin_until(lambda: any(level_of(m) == DiagnosticStatus.STALE for m in stack.diagnostics[seen:]), 3.0)
    stale = next(m for m in stack.diagnostics[seen:] if level_of(m) == DiagnosticStatus.STALE)
    assert "no step for" in stale.status[0].message


@pytest.mark.slow
def test_latency_over_the_threshold_warns(start_node, probe):
    start_node("safety_monitor_node", {"record": False, "latency_warn_ms": 10.0, "latency_error_ms": 100.0, **FAST})
    stack = FakeStack(probe)
    stack.event("start")
    run_steps(stack, 2)  # the fake policy reports 12.5 ms
    assert stack.safety[-1].level == SafetyTerms.WARN
    assert "inference_latency_ms 12.5 > 10" in stack.safety[-1].alerts


def test_halt_is_published_after_n_consecutive_steps_over_the_threshold(start_node, probe, references_file):
    start_node("safety_monitor_node", {"references": str(references_file), "record": False, "halt_enabled": True,
                                       "halt_metric": "am_e_step", "halt_threshold": 0.0, "halt_steps": 3, **FAST})
    stack = FakeStack(probe)
    stack.event("start")
    run_steps(stack, 2)
    probe.spin_for(0.3)
    assert stack.halts == []
    run_steps_from = stack.step(2)
    stack.wait_safety(3)
    assert probe.spin_until(lambda: len(stack.halts) == 1, TIMEOUT)
    assert stack.halts[0].data.startswith("am_e_step > 0 for 3 consecutive steps")
    assert "HALT" in stack.safety[2].alerts and run_steps_from


def test_an_episode_is_recorded_to_a_bag_the_reader_reads_back_untouched(start_node, probe, tmp_path):
    node = start_node("safety_monitor_node", {"bag_dir": str(tmp_path / "bags"), "policy_name": "expert", "noise_preset": "none",
                                              **FAST})
    stack = FakeStack(probe, images=True, recording=True)
    stack.event("start", seed=11)
    stamps = run_steps(stack, 5)
    probe.spin_for(0.3)  # best-effort images of the last step
    stack.event("end", stamp=stamps[-1], steps=4, success=True, reason="success")
    assert node.wait_for_output("bag finalised", TIMEOUT), node.log_tail()
    probe.spin_for(0.3)  # the probe's own raw copies of the last messages
    bag = tmp_path / "bags" / "expert_none_seed11_ep0000"
    reader = BagReader(bag)
    assert reader.closed and reader.metadata["seed"] == "11" and reader.metadata["policy"] == "expert"
    assert reader.metadata["end_success"] == "true"
    for topic in (topics.POLICY_ACTION, topics.EE_POSES, topics.JOINT_STATES, topics.CLOCK, topics.POLICY_STATUS,
                  topics.EPISODE_EVENTS):
        recorded = [(m.log_time_ns, bytes(m.message)) for m in reader.messages([topic], raw=True)]
        assert len(recorded) == len(stack.received[topic]) == len(stack.published[topic]), topic
        for (_, data), received in zip(recorded, stack.received[topic], strict=True):
            # Two DDS readers may see the same sample with or without the final CDR alignment
            # padding (up to 3 bytes, counted in the encapsulation options), so compare up to it.
            assert data[4:len(received)] == received[4:] and len(data) - len(received) in range(-3, 4), topic
        assert all(time >= START_NS for time, _ in recorded)
    actions = list(reader.messages([topics.POLICY_ACTION], raw=True))
    assert [m.log_time_ns for m in actions] == stamps
    assert reader.topics[topics.SAFETY].message_count == 5
    assert reader.topics[topics.CAMERA_IMAGE].message_count >= 4  # best effort: a lost frame is possible
    assert int(reader.metadata["start_wall_time_ns"]) > 1_700_000_000 * 10**9  # not 1970: log times are sim time

    # Each topic's QoS is what its publisher offers, in metadata.yaml and in the MCAP channels
    # (read here with the mcap library and PyYAML, not our reader).
    import yaml
    from mcap.reader import make_reader

    listed = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]["topics_with_message_count"]
    in_yaml = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"] for t in listed}
    (mcap_file,) = bag.glob("*.mcap")
    with mcap_file.open("rb") as handle:
        channels = make_reader(handle).get_summary().channels.values()
        in_mcap = {c.topic: yaml.safe_load(c.metadata["offered_qos_profiles"]) for c in channels}
    expected = {
        topics.CAMERA_IMAGE: ("best_effort", "volatile", "keep_last", 5),
        topics.EPISODE_EVENTS: ("reliable", "transient_local", "keep_last", 1),
        topics.JOINT_STATES: ("reliable", "volatile", "keep_last", 1000),
        topics.SAFETY: ("reliable", "transient_local", "keep_last", 1),
    }
    for topic, want in expected.items():
        for profiles in (in_yaml[topic], in_mcap[topic]):
            (profile,) = profiles  # one publisher
            assert (profile["reliability"], profile["durability"], profile["history"], profile["depth"]) == want, topic


def test_the_recorder_says_ready_only_once_every_topic_has_a_publisher_and_names_an_episode_it_cannot_record(
    start_node, probe, tmp_path
):
    # More free space than any disk has: the first episode's bag cannot be opened.
    node = start_node("safety_monitor_node", {"bag_dir": str(tmp_path / "bags"), "expected_bag_mb": 1e12, **FAST})
    received = probe.collect(RecorderStatusMessage, topics.RECORDER_STATUS, RECORDER_STATUS_QOS)
    statuses = lambda: [RecorderStatus.parse(read_key_values(m)) for m in received]  # noqa: E731
    stack = FakeStack(probe, recording=True, until_ready=False)
    probe.spin_for(0.5)
    assert statuses() == []  # the sim's, the noise node's and the chunk topics have no publisher yet
    rest = [probe.node.create_publisher(kind, topic, qos) for kind, topic, qos in (
        (Image, topics.CAMERA_IMAGE, IMAGE_QOS), (SimStepMessage, topics.SIM_STEP, STATE_QOS),
        (JointTrajectory, topics.POLICY_CHUNK, STATE_QOS), (JointTrajectory, topics.POLICY_TRAJECTORY, STATE_QOS),
        (JointState, topics.COMMAND, STATE_QOS),
        (NoiseEvent, topics.NOISE_EVENT, STATE_QOS))]
    assert probe.spin_until(lambda: len(statuses()) == 1, TIMEOUT) and rest, node.log_tail()
    ((ready,),) = [statuses()]
    assert ready.state == "ready" and ready.topics >= 13
    stack.event("start", episode_id=4, seed=9)
    assert probe.spin_until(lambda: len(statuses()) == 2, TIMEOUT)
    failed = statuses()[1]
    assert (failed.state, failed.episode_id) == ("failed", 4) and "cannot open its bag" in failed.reason


def test_sigterm_finalises_the_open_bag(start_node, probe, tmp_path):
    node = start_node("safety_monitor_node", {"bag_dir": str(tmp_path / "bags"), "policy_name": "pol", "noise_preset": "lvl", **FAST})
    stack = FakeStack(probe, recording=True)
    stack.event("start", seed=2)
    run_steps(stack, 3)
    node.signal_group(signal.SIGTERM)
    assert node.wait_for_output("bag finalised", TIMEOUT), node.log_tail()
    reader = BagReader(tmp_path / "bags" / "pol_lvl_seed2_ep0000")
    assert reader.closed and reader.topics[topics.POLICY_ACTION].message_count == 3


def test_acorn_watch_shows_the_live_safety_view(start_node, probe, ros_env, references_file):
    start_node("safety_monitor_node", {"references": str(references_file), "record": False, **FAST})
    stack = FakeStack(probe)
    stack.event("start")
    watch = subprocess.Popen([sys.executable, "-m", "acorn.cli", "watch", "--count", "3", "--timeout", str(TIMEOUT)],
                             env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        # Steps until watch has seen its 3 (its start-up, discovery included, takes seconds on a busy machine).
        deadline, step = time.monotonic() + TIMEOUT, 0
        while watch.poll() is None and time.monotonic() < deadline:
            stack.step(step)
            step += 1
            probe.spin_for(0.1)
        output, _ = watch.communicate(timeout=TIMEOUT)
    finally:
        if watch.poll() is None:
            watch.kill()
    assert watch.returncode == 0, output
    lines = [line for line in output.splitlines() if "AM-J" in line]
    assert len(lines) == 3, output
    assert re.match(r"\[OK   \] ep 0 step \d+ AM-J \d\.\d{4} \(\d\.\d{4}\) AM-E .* TDL \d/\d/\d$", lines[0]), output


def probe_exit(node) -> int | None:  # type: ignore[no-untyped-def]
    try:
        return node.popen.wait(timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        return None


def test_invalid_image_recording_stops_the_node_with_the_choices(start_node):
    node = start_node("safety_monitor_node", {"image_recording": "gif"}, wait_ready=False)
    assert node.wait_for_output("error:", TIMEOUT), node.log_tail()
    assert probe_exit(node) == 2
    assert "raw, compressed, compressed:png, every_nth:N, off" in node.log_text()
    assert "Traceback" not in node.log_text()


def test_a_bag_dir_that_is_a_regular_file_stops_the_node_at_start_up(start_node, tmp_path):
    (tmp_path / "bags").write_text("")
    node = start_node("safety_monitor_node", {"bag_dir": str(tmp_path / "bags")}, wait_ready=False)
    assert node.wait_for_output("error:", TIMEOUT), node.log_tail()
    assert probe_exit(node) == 2
    assert "bags is a file, not a folder; give a folder to record into" in node.log_text()
    assert "Traceback" not in node.log_text()


def test_the_bag_holds_the_sent_and_recorded_counts_per_topic_and_names_the_losses(start_node, probe, tmp_path):
    node = start_node("safety_monitor_node", {"bag_dir": str(tmp_path / "bags"), "policy_name": "expert",
                                              "noise_preset": "none", **FAST})
    stack = FakeStack(probe, recording=True)
    stack.event("start", seed=11)
    stamps = run_steps(stack, 5)
    end = {"event": "end", "episode_id": 0, "seed": 11, "steps": 4, "max_reward": 0, "success": True,
           "reason": "success", f"{topics.SENT_KEY_PREFIX}{topics.JOINT_STATES}": 7}  # the sim says it sent 7
    stack.event_pub.publish(payload_message(interfaces.EPISODE_EVENT, end, stamps[-1]))
    assert node.wait_for_output("bag finalised", TIMEOUT), node.log_tail()
    metadata = BagReader(tmp_path / "bags" / "expert_none_seed11_ep0000").metadata
    assert (metadata[f"sent:{topics.JOINT_STATES}"], metadata[f"recorded:{topics.JOINT_STATES}"]) == ("7", "5")
    # No count from the sim for the policy's actions: the publication sequence numbers say 5 were sent.
    assert (metadata[f"sent:{topics.POLICY_ACTION}"], metadata[f"recorded:{topics.POLICY_ACTION}"]) == ("5", "5")
    assert metadata["lost_messages"] == f"{topics.JOINT_STATES} 5/7"
