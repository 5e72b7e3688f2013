"""The noise and monitor nodes' robot mode, in-process: a run of the scripted expert through the
sim's robot face (Interbotix naming), perturbed by RunNoise, watched and recorded by RunMonitor,
its bag scored offline by an independent read."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from acorn import topics
from acorn.bag import messages
from acorn.bag.episodes import read_episode_records
from acorn.deploy.monitor_config import MonitorStageConfig, RecordingConfig
from acorn.deploy.monitor_stage import MonitorStage
from acorn.deploy.recording import parse_image_recording
from acorn.expert import ExpertPolicy
from acorn.noise import NoiseSpec, perturb_points
from acorn.payloads import EpisodeEvent
from acorn.robot import load_joint_map
from acorn.robot.policy_run import RobotRun, RobotRunConfig
from acorn.robot.run_monitor import RunMonitor, recorded_topics, run_metadata
from acorn.robot.run_noise import RobotPlan, RunNoise
from acorn.robot.run_steps import RunSteps
from acorn.robot.sim_robot import SimRobot
from acorn.safety.report import format_table
from acorn.safety.scoring import score_episodes
from acorn.sim import AlohaSim, SimConfig
from acorn.sim.constants import DT_NS
from acorn.sim.kinematics import EndEffectors

REFERENCES = Path(__file__).resolve().parents[2] / "checkpoints" / "references.safetensors"
ROBOT_TOPICS = {"robot_joint_state_topic": "/joint_states", "robot_image_topic": "/camera/top/image_raw",
                "plan_topic": "/acorn/policy/trajectory", "controller_topic": "/arm_controller/joint_trajectory"}


class RobotStack:
    """SimRobot -> RobotRun -> RunNoise -> SimRobot, and RunMonitor hearing all of it, tick by tick."""

    def __init__(self, bag_dir: Path, noise: str = "normal", action_signal: str = "policy") -> None:
        self.map = load_joint_map("interbotix_aloha")
        self.sim = AlohaSim(SimConfig(image_height=48, image_width=64, end_on_success=False, image_period=1))
        self.lines: list[str] = []
        log = self.log
        self.robot = SimRobot(self.sim, self, log, self.map)
        self.run = RobotRun(ExpertPolicy(), self.map, RobotRunConfig(max_steps=150), self, log)
        self.noise = RunNoise(NoiseSpec.parse(noise), self.map, self.forward, log)
        config = MonitorStageConfig(
            action_signal=action_signal, references=str(REFERENCES), policy_label="expert", noise_label=noise,
            recording=RecordingConfig(bag_dir, parse_image_recording("none"), 0),
        )
        self.stage = MonitorStage(config, self, log, recorded=recorded_topics(ROBOT_TOPICS),
                                  image_topic=ROBOT_TOPICS["robot_image_topic"],
                                  metadata=run_metadata(self.map, ROBOT_TOPICS, 200_000_000))
        self.monitor = RunMonitor(self.stage, RunSteps(self.map, EndEffectors()), log)
        self.safety_values: dict[int, dict[str, object]] = {}
        self.plans: list[tuple[int, np.ndarray]] = []
        self.now_ns = 0

    def log(self, level: str, text: str) -> None:
        self.lines.append(f"{level}: {text}")

    # SimRobot's outputs -> the policy's run and the monitor (recorded as their CDR)
    def joint_state(self, stamp_ns, names, position, velocity) -> None:  # type: ignore[no-untyped-def]
        self.run.joint_state(stamp_ns, names, position, velocity)
        self.stage.raw("/joint_states", messages.joint_state(stamp_ns, names, position, velocity))
        self.monitor.joint_state(stamp_ns, names, position, self.now_ns / 1e9)

    def image(self, stamp_ns, frame) -> None:  # type: ignore[no-untyped-def]
        self.run.image(stamp_ns, frame)

    # RobotRun's outputs: plans to the noise node and the monitor; run events to both
    def trajectory(self, stamp_ns, names, times_ns, points) -> None:  # type: ignore[no-untyped-def]
        self.plans.append((stamp_ns, np.array(points)))
        self.stage.raw(ROBOT_TOPICS["plan_topic"], messages.joint_trajectory(stamp_ns, names, points, 0.0, times_ns))
        self.monitor.plan(stamp_ns, names, times_ns, points)
        self.noise.plan(RobotPlan(stamp_ns, names, times_ns, np.asarray(points)))

    def run_event(self, stamp_ns: int, event: EpisodeEvent) -> None:
        values = {key: str(value) for key, value in event.values().items()}
        self.stage.raw(topics.RUN_EVENTS, messages.payload_cdr(stamp_ns, "acorn_interfaces/msg/EpisodeEvent", event.values()))
        self.noise.run_event(values, stamp_ns)
        self.monitor.run_event(values, stamp_ns, self.now_ns / 1e9)

    # RunNoise's output -> the controller (and the monitor's command stream)
    def forward(self, plan: RobotPlan, noised: np.ndarray | None) -> None:
        points = plan.points if noised is None else noised
        self.stage.raw(ROBOT_TOPICS["controller_topic"],
                       messages.joint_trajectory(plan.stamp_ns, plan.names, points, 0.0, plan.times_ns))
        self.monitor.command(plan.stamp_ns, plan.names, plan.times_ns, points)
        assert self.robot.trajectory(plan.stamp_ns, plan.names, plan.times_ns, points, self.now_ns) is None

    # MonitorStage's outputs
    def safety(self, stamp_ns, values, level, alerts) -> None:  # type: ignore[no-untyped-def]
        self.safety_values[int(values["step"])] = dict(values)
        if self.stage.recording:
            self.stage.record(topics.SAFETY, messages.safety_terms(stamp_ns, values))

    def halt(self, reason: str) -> None:
        raise AssertionError(f"no halt configured, got {reason}")

    def recorder_status(self, status, stamp_ns) -> None:  # type: ignore[no-untyped-def]
        self.lines.append(f"recorder: {status}")

    def ticks(self, count: int) -> None:
        for _ in range(count):
            self.now_ns += DT_NS
            self.robot.control_tick(self.now_ns)
            self.run.tick(self.now_ns)

    def one_run(self, seed: int) -> None:
        self.robot.reset(seed)
        self.ticks(3)
        assert self.run.start(self.now_ns, seed=seed) is None
        self.ticks(160)
        self.stage.close_bag()
        self.sim.close()


@pytest.fixture(scope="module")
def noised_run(tmp_path_factory: pytest.TempPathFactory) -> RobotStack:
    stack = RobotStack(tmp_path_factory.mktemp("bags"))
    stack.one_run(2)
    return stack


def test_the_noise_node_perturbs_each_plan_point_with_the_noise_of_its_own_step(noised_run: RobotStack) -> None:
    stack = noised_run
    assert stack.noise.noised == 6 and stack.noise.unchanged == 1  # 150 steps, a chunk every 25; the stop's hold
    start_ns = stack.run._start_ns
    stamp, points = stack.plans[1]  # the second chunk
    policy_points = np.stack([stack.map.to_policy(stack.map.robot_names, row) for row in points])
    expected, events = perturb_points(policy_points, NoiseSpec.parse("normal"), seed=2,
                                      first_step=round((stamp - start_ns) / DT_NS))
    assert any(event.activated for event in events)
    step = round((stamp - start_ns) / DT_NS) + 3
    record = read_episode_records(next(Path(stack.stage.config.recording.bag_dir).iterdir()))[0]  # type: ignore[union-attr]
    row = step - record.info["first_step"]  # the recorded command of a step = its plan point, noised
    np.testing.assert_allclose(record.commands[row], expected[3], atol=1e-12)
    assert not np.allclose(expected, policy_points)


def test_a_robot_run_is_recorded_and_scored_offline_as_the_monitor_computed_it_online(noised_run: RobotStack) -> None:
    stack = noised_run
    bags = list(Path(stack.stage.config.recording.bag_dir).iterdir())  # type: ignore[union-attr]
    assert len(bags) == 1 and "seed2" in bags[0].name
    records = read_episode_records(bags)
    assert len(records) == 1
    record = records[0]
    assert record.complete, record.info
    assert not record.success_known and record.info["interface"] == "robot"
    assert record.length == 150 - record.info["first_step"] and record.info["missing_steps"] == []
    assert not np.allclose(record.commands, record.policy_actions)  # NORMAL noise fired on some steps
    # the online live topic's AM-J step values = the offline terms of the same steps
    from acorn.data.references import TrainingReferences
    from acorn.safety.scoring import EpisodeTermsCache

    online = [stack.safety_values[step]["am_j_step"] for step in range(record.info["first_step"], 150)]
    assert all(isinstance(v, float) and math.isfinite(v) for v in online)
    references = TrainingReferences.load(REFERENCES)
    terms = EpisodeTermsCache(references, "policy")(record)
    np.testing.assert_allclose(terms.am_j, np.mean(online), rtol=1e-9)
    scores = score_episodes(records, references)
    group = scores.groups[0]
    assert group.outcome_unknown == 1 and group.failed == 0
    assert math.isnan(group.sr) and math.isnan(group.acr) and math.isnan(group.am_j)
    assert math.isfinite(group.am_j_all) and math.isfinite(group.am_e_all)
    assert "1 run(s) on a robot, which reports no task success" in format_table(scores)
