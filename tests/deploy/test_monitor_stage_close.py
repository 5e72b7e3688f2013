"""When MonitorStage finalises an ended episode's bag: after close_grace, or in lockstep as soon as
every message the episode sent is in, or (an end event without a step count) once the stack has
been quiet for close_quiet (real bags written to tmp_path, read back)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from acorn import interfaces, topics
from acorn.bag import messages
from acorn.bag.metadata import METADATA_FILE
from acorn.deploy.monitor_config import MonitorStageConfig, RecordingConfig
from acorn.deploy.monitor_stage import MonitorStage
from acorn.deploy.recording import parse_image_recording
from acorn.payloads import EpisodeEvent, format_value

JOINTS = [f"j{index}" for index in range(14)]


class Outputs:
    def safety(self, *args: object) -> None: ...

    def halt(self, reason: str) -> None: ...

    def recorder_status(self, *args: object) -> None: ...


def event(kind: str, *, steps: int = 0) -> dict[str, str]:
    values = EpisodeEvent(event=kind, episode_id=0, seed=7, steps=steps, max_reward=0, success=False,
                          reason="step_limit" if kind == "end" else "").values()
    return {key: format_value(value) for key, value in values.items()}


def run_to_end(tmp_path: Path, quiet_s: float, *, counted: bool = False) -> tuple[MonitorStage, Path]:
    """An episode of two commands whose end event gives no step count unless ``counted`` (so
    only close_quiet or close_grace can close it)."""
    config = MonitorStageConfig(
        close_grace_s=0.5, close_quiet_s=quiet_s,
        recording=RecordingConfig(tmp_path, parse_image_recording("off"), 0),
    )
    stage = MonitorStage(config, Outputs(), lambda level, text: None)
    stage.episode_event(event("start"), 0, now_s=10.0)
    for step in range(3):
        stage.raw(topics.JOINT_STATES, messages.joint_state(step * 20_000_000, JOINTS, np.zeros(14)), now_s=10.0 + step * 0.01)
    end = event("end", steps=2)
    if not counted:
        del end["steps"]
    stage.episode_event(end, 40_000_000, now_s=10.03)
    stage.raw(topics.EPISODE_EVENTS, messages.key_values(40_000_000, "episode", event("end", steps=2)), now_s=10.03)
    (bag,) = [path for path in tmp_path.iterdir() if path.is_dir()]
    return stage, bag


def test_lockstep_closes_once_quiet_and_a_late_message_is_kept(tmp_path: Path) -> None:
    stage, bag = run_to_end(tmp_path, quiet_s=0.1)
    stage.close_due(10.08)
    assert stage.close_pending and not (bag / METADATA_FILE).exists()
    # A straggler of the last step within the quiet time restarts it and is in the bag.
    stage.raw(topics.POLICY_ACTION, messages.joint_state(40_000_000, JOINTS, np.ones(14)), now_s=10.09)
    stage.close_due(10.15)
    assert stage.close_pending
    stage.close_due(10.2)
    assert not stage.close_pending and (bag / METADATA_FILE).is_file()
    from acorn.bag.reader import BagReader

    assert BagReader(bag).topics[topics.POLICY_ACTION].message_count == 1


@pytest.mark.parametrize("quiet_s", [0.0])
def test_without_quiet_close_the_whole_grace_is_waited(tmp_path: Path, quiet_s: float) -> None:
    """What real time gets (its policy may still be publishing after the end event)."""
    stage, bag = run_to_end(tmp_path, quiet_s)
    stage.close_due(10.45)
    assert stage.close_pending
    stage.close_due(10.53)
    assert not stage.close_pending and (bag / METADATA_FILE).is_file()


def test_realtime_parameters_turn_the_quiet_close_off() -> None:
    from acorn.deploy.monitor_config import PARAMETERS

    defaults = {spec.name: spec.default for spec in PARAMETERS}
    for mode, expected in (("lockstep", defaults["close_quiet"]), ("realtime", 0.0)):
        values = {**defaults, "mode": mode}
        assert MonitorStageConfig.from_parameters(values.__getitem__).close_quiet_s == expected


def test_lockstep_closes_as_soon_as_every_message_the_episode_sent_is_in(tmp_path: Path) -> None:
    config = MonitorStageConfig(
        close_grace_s=0.5, close_quiet_s=0.1, recording=RecordingConfig(tmp_path, parse_image_recording("off"), 0),
    )
    stage = MonitorStage(config, Outputs(), lambda level, text: None)
    stage.episode_event(event("start"), 0, now_s=10.0)
    for step in range(3):  # two commands: observations at t0, t1, t2
        stage.raw(topics.JOINT_STATES, messages.joint_state(step * 20_000_000, JOINTS, np.zeros(14)), now_s=10.0)
    per_command = [topics.POLICY_ACTION, topics.POLICY_STATUS, topics.COMMAND, topics.NOISE_EVENT, topics.SAFETY]
    for step in range(2):
        for topic in per_command[:-2] if step == 1 else per_command:  # the last noise event and safety are late
            data = (messages.joint_state(step * 20_000_000, JOINTS, np.ones(14)) if topic in (
                topics.POLICY_ACTION, topics.COMMAND) else messages.key_values(step * 20_000_000, "x", {"step": str(step)}))
            stage.raw(topic, data, now_s=10.0)
    # A lost camera frame or /clock sample is never resent: the close does not wait for them.
    end = {**event("end", steps=2), f"{topics.SENT_KEY_PREFIX}{topics.JOINT_STATES}": "3",
           f"{topics.SENT_KEY_PREFIX}{topics.CAMERA_IMAGE}": "1", f"{topics.SENT_KEY_PREFIX}{topics.CLOCK}": "3"}
    stage.episode_event(end, 40_000_000, now_s=10.01)
    (bag,) = [path for path in tmp_path.iterdir() if path.is_dir()]
    stage.close_due(10.02)
    assert stage.close_pending and not stage.bag_whole  # step 1's noise event and safety are missing
    stage.raw(topics.NOISE_EVENT, messages.payload_cdr(20_000_000, interfaces.NOISE_EVENT, {"step": 1}), now_s=10.02)
    stage.close_due(10.021)
    assert stage.close_pending
    stage.raw(topics.SAFETY, messages.key_values(20_000_000, "x", {"step": "1"}), now_s=10.022)
    stage.close_due(10.023)  # long before close_quiet (0.1 s) has passed
    assert not stage.close_pending and (bag / METADATA_FILE).is_file()
    from acorn.bag.reader import BagReader

    counts = {name: info.message_count for name, info in BagReader(bag).topics.items()}
    assert counts[topics.JOINT_STATES] == 3 and all(counts[topic] == 2 for topic in per_command)


def test_a_counted_episode_missing_a_message_waits_the_grace_not_the_quiet_time(tmp_path: Path) -> None:
    """A reliable sample lost on the way holds back every later one of its topic until it is
    resent: silence then does not mean the bag is whole."""
    stage, bag = run_to_end(tmp_path, quiet_s=0.1, counted=True)  # no action, command, ... arrived
    stage.close_due(10.3)
    assert stage.close_pending and not stage.bag_whole and not (bag / METADATA_FILE).exists()
    stage.close_due(10.53)
    assert not stage.close_pending and (bag / METADATA_FILE).is_file()


class Recorded(Outputs):
    def __init__(self) -> None:
        self.stamps: list[int] = []

    def safety(self, stamp_ns: int, *args: object) -> None:  # type: ignore[override]
        self.stamps.append(stamp_ns)


@pytest.mark.parametrize("end_first", [False, True], ids=["end-after-the-step", "end-before-the-step"])
def test_the_last_step_is_the_episodes_whether_its_messages_or_the_end_event_arrive_first(end_first: bool) -> None:
    """Issue 27 (found by the stock-vs-fast-path stress run): the end event comes from the sim and
    the last step's action from the policy, on other topics; when the end was served first, the
    last step was taken for the next episode's and never computed (119 safety records in a bag of
    120 steps)."""
    outputs = Recorded()
    stage = MonitorStage(MonitorStageConfig(), outputs, lambda level, text: None)
    stage.episode_event(event("start"), 0, now_s=1.0)
    last = 2
    for step in range(last + 1):
        if step == last and end_first:
            stage.episode_event(event("end", steps=last + 1), last * 20_000_000, now_s=1.1)
        stamp = step * 20_000_000
        stage.action(stamp, np.zeros(14), now_s=1.0)
        stage.ee_poses(stamp, np.zeros((2, 3)), now_s=1.0)
    if not end_first:
        stage.episode_event(event("end", steps=last + 1), last * 20_000_000, now_s=1.1)
    assert outputs.stamps == [0, 20_000_000, 40_000_000]
    # a step after the end's stamp is still not this episode's (it waits for the next start)
    stage.action(60_000_000, np.zeros(14), now_s=1.2)
    stage.ee_poses(60_000_000, np.zeros((2, 3)), now_s=1.2)
    assert outputs.stamps == [0, 20_000_000, 40_000_000]
