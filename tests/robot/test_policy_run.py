"""A policy driving the sim's robot face through standard interfaces only, in-process."""

from __future__ import annotations

import numpy as np
import pytest

from acorn.expert import ExpertPolicy
from acorn.payloads import EpisodeEvent
from acorn.robot import load_joint_map
from acorn.robot.policy_run import START_POSE, RobotRun, RobotRunConfig
from acorn.robot.sim_robot import SimRobot
from acorn.sim import AlohaSim, SimConfig
from acorn.sim.constants import DT_NS


class Loop:
    """SimRobot (showing a robot's naming) -> RobotRun -> trajectories -> SimRobot, tick by tick."""

    def __init__(self, joint_map: str = "sim", config: RobotRunConfig | None = None) -> None:
        self.map = load_joint_map(joint_map)
        self.sim = AlohaSim(SimConfig(image_height=48, image_width=64, end_on_success=False, image_period=1))
        self.lines: list[str] = []
        self.ended: list[tuple[str, int]] = []
        self.events: list[tuple[int, EpisodeEvent]] = []
        self.robot = SimRobot(self.sim, self, lambda level, text: self.lines.append(text), self.map)
        self.run = RobotRun(ExpertPolicy(), self.map, config or RobotRunConfig(), self,
                            lambda level, text: self.lines.append(text))
        self.now_ns = 0
        self.drop_images = False

    # SimRobot's outputs (in the robot's names and units), in another order as a robot may send them
    def joint_state(self, stamp_ns, names, position, velocity) -> None:  # type: ignore[no-untyped-def]
        assert names[6] == self.map.robot_names[6]
        self.run.joint_state(stamp_ns, list(names)[::-1], position[::-1], [])  # velocity left empty

    def image(self, stamp_ns, frame) -> None:  # type: ignore[no-untyped-def]
        if not self.drop_images:
            self.run.image(stamp_ns, frame)

    # RobotRun's outputs (the robot's names and units) straight into the robot
    def trajectory(self, stamp_ns, names, times_ns, points) -> None:  # type: ignore[no-untyped-def]
        assert self.robot.trajectory(stamp_ns, names, times_ns, points, self.now_ns) is None

    def run_event(self, stamp_ns: int, event: EpisodeEvent) -> None:
        self.events.append((stamp_ns, event))
        if event.event == "end":
            self.ended.append((event.reason, event.steps))

    def ticks(self, count: int) -> None:
        for _ in range(count):
            self.now_ns += DT_NS
            self.robot.control_tick(self.now_ns)
            self.run.tick(self.now_ns)


def test_the_scripted_expert_through_joint_names_and_gripper_units_of_a_real_aloha_transfers_the_cube() -> None:
    loop = Loop("interbotix_aloha")
    loop.robot.reset(2)
    loop.ticks(3)
    assert loop.run.start(loop.now_ns, seed=2) is None
    loop.ticks(420)
    assert loop.robot.success, loop.lines[-5:]
    assert loop.ended == [("time_limit", 400)] and loop.run.chunks == 16  # 400 steps, a chunk every 25
    held = loop.robot.follower.command(loop.now_ns)
    loop.ticks(30)
    np.testing.assert_array_equal(loop.robot.follower.command(loop.now_ns), held)  # stopped: held, not the old chunk
    loop.sim.close()


def test_a_run_does_not_start_away_from_the_start_pose_or_without_streams() -> None:
    loop = Loop()
    assert loop.run.start(0) == "no joint states received yet"
    loop.robot.reset(0)
    loop.ticks(2)
    assert loop.run.start(loop.now_ns) is None
    loop.run.stop(now_ns=loop.now_ns)
    assert loop.ended[-1][0] == "stopped"
    bent = START_POSE.copy()
    bent[2] += 0.5
    loop.run.joint_state(loop.now_ns, list(loop.map.robot_names), bent, np.zeros(14))
    assert "not at the start pose: left_arm_elbow is 1.660" in (loop.run.start(loop.now_ns) or "")
    loop.sim.close()


def test_a_camera_that_stops_stops_the_run_and_holds_the_arms() -> None:
    loop = Loop(config=RobotRunConfig(max_observation_age_s=0.1))
    loop.robot.reset(1)
    loop.ticks(2)
    assert loop.run.start(loop.now_ns, seed=1) is None
    loop.ticks(50)
    loop.drop_images = True
    loop.ticks(10)
    assert loop.ended and loop.ended[0][0] == "stale"
    assert any("camera frames are stale" in line for line in loop.lines)
    held = loop.robot.follower.command(loop.now_ns + 10 * DT_NS)
    loop.ticks(20)
    np.testing.assert_allclose(loop.robot.follower.command(loop.now_ns), held)  # no new plan, the hold stays
    loop.sim.close()


def test_a_late_tick_ends_the_run_at_the_time_limit_and_reports_the_steps_it_lasted() -> None:
    """The limit is checked when the node's timer ticks: a tick that comes a period late (a loaded
    machine) ends the run there, and the end says 101 steps, not the 100 asked for."""
    loop = Loop(config=RobotRunConfig(max_steps=100))
    loop.robot.reset(1)
    loop.ticks(2)
    start_ns = loop.now_ns
    assert loop.run.start(start_ns, seed=1) is None
    loop.ticks(99)
    assert loop.run.running and not loop.ended
    loop.now_ns += DT_NS  # the tick of step 100 is skipped
    loop.ticks(1)
    assert loop.ended == [("time_limit", 101)] and not loop.run.running
    assert loop.events[-1][0] == start_ns + 101 * DT_NS  # the end's stamp: when it stopped
    loop.sim.close()


def test_a_robot_lacking_a_joint_is_refused_by_name() -> None:
    from acorn.robot import JointMapError

    loop = Loop("interbotix_aloha")
    with pytest.raises(JointMapError, match="follower_right/gripper"):
        loop.run.joint_state(0, list(loop.map.robot_names)[:-1], np.zeros(13), np.zeros(13))
    loop.sim.close()


def test_adapted_replanning_replans_sooner_the_older_the_observations_come() -> None:
    """replan_steps -1: the period is execute_steps minus the measured lead (twice the observation's
    age plus the inference time): observations 100 ms old make a lead of at least 10 steps."""
    loop = Loop(config=RobotRunConfig(replan_steps=-1, execute_steps=25, max_observation_age_s=0.5))
    late: list[tuple[int, list[str], np.ndarray]] = []

    def delayed(stamp_ns, names, position, velocity) -> None:  # type: ignore[no-untyped-def]
        late.append((stamp_ns, list(names), np.array(position)))
        if len(late) > 5:  # each joint state reaches the run 5 ticks (100 ms) late
            old_stamp, old_names, old_position = late.pop(0)
            loop.run.joint_state(old_stamp, old_names[::-1], old_position[::-1], [])

    loop.joint_state = delayed  # type: ignore[method-assign]
    loop.robot.reset(1)
    loop.ticks(8)
    assert loop.run.start(loop.now_ns - 5 * DT_NS, seed=1) is None  # the run's step 0: the newest state it has
    loop.ticks(100)
    assert loop.run.lead_steps >= 10 and loop.run.replan_period() == 25 - loop.run.lead_steps
    assert loop.run.chunks >= 100 // loop.run.replan_period()
    loop.sim.close()
