"""The sim's robot face: free-running ticks, joint states, trajectories followed, reset."""

from __future__ import annotations

import numpy as np
import pytest

from acorn.expert import plan_episode
from acorn.robot.sim_robot import SimRobot
from acorn.sim import AlohaSim, SimConfig
from acorn.sim.constants import DT_NS
from acorn.task import JOINT_NAMES


class Collected:
    def __init__(self) -> None:
        self.states: list[tuple[int, np.ndarray]] = []
        self.images: list[int] = []

    def joint_state(self, stamp_ns, names, position, velocity) -> None:  # type: ignore[no-untyped-def]
        assert tuple(names) == JOINT_NAMES
        self.states.append((stamp_ns, np.array(position)))

    def image(self, stamp_ns, frame) -> None:  # type: ignore[no-untyped-def]
        self.images.append(stamp_ns)


@pytest.fixture
def robot():  # type: ignore[no-untyped-def]
    sim = AlohaSim(SimConfig(render_images=False, end_on_success=False, max_steps=400))
    out = Collected()
    lines: list[str] = []
    yield SimRobot(sim, out, lambda level, text: lines.append(text)), out, lines
    sim.close()


def test_the_expert_plan_sent_as_one_trajectory_is_followed_tick_by_tick_as_the_sims_own_replay(robot) -> None:  # type: ignore[no-untyped-def]
    sim_robot, out, _ = robot
    seed = 1
    start = sim_robot.reset(seed)
    plan = plan_episode(seed).actions  # (400, 14)
    t0 = 10 * DT_NS
    # point k is the command of the tick at t0 + (k + 1) * DT: the robot clock's own times
    assert sim_robot.trajectory(t0, JOINT_NAMES, [(k + 1) * DT_NS for k in range(len(plan))], plan, now_ns=t0) is None
    for k in range(len(plan)):
        sim_robot.control_tick(t0 + (k + 1) * DT_NS)
    assert sim_robot.success and sim_robot.reward == 4  # the transfer done by the robot face
    with AlohaSim(SimConfig(render_images=False, end_on_success=False)) as replay:
        replay.reset(seed)
        for action in plan:
            last = replay.step(action)
    np.testing.assert_array_equal(out.states[-1][1], last.observation.qpos)
    assert [stamp for stamp, _ in out.states] == [t0 + (k + 1) * DT_NS for k in range(len(plan))]
    np.testing.assert_array_equal(sim_robot.follower.command(t0), start.qpos)  # where the plan started from


def test_without_a_trajectory_the_arms_hold_the_start_pose_and_after_the_limit_the_physics_holds(robot) -> None:  # type: ignore[no-untyped-def]
    sim_robot, out, _ = robot
    start = sim_robot.reset(0)
    for tick in range(1, 403):
        sim_robot.control_tick(tick * DT_NS)
    assert sim_robot.counters.held_ticks == 2 and len(out.states) == 402
    np.testing.assert_allclose(out.states[0][1], start.qpos, atol=2e-3)  # the position servos hold it
    np.testing.assert_array_equal(out.states[-1][1], out.states[-2][1])


def test_a_bad_trajectory_is_refused_with_its_reason_and_a_trajectory_before_reset_too(robot) -> None:  # type: ignore[no-untyped-def]
    sim_robot, _, lines = robot
    assert "reset service" in (sim_robot.trajectory(0, JOINT_NAMES, [0], [np.zeros(14)], now_ns=0) or "")
    sim_robot.reset(0)
    assert "missing right_arm_gripper" in (sim_robot.trajectory(0, JOINT_NAMES[:-1], [0], [np.zeros(13)], now_ns=0) or "")
    assert sim_robot.counters.refused_trajectories == 1 and "trajectory refused" in lines[-1]


def test_with_a_joint_map_the_sim_shows_that_robots_names_and_units_and_takes_its_trajectories() -> None:
    from acorn.robot import load_joint_map

    out = Collected.__new__(Collected)
    out.states, out.images = [], []
    received: list[tuple[list[str], np.ndarray]] = []
    out.joint_state = lambda stamp, names, position, velocity: received.append((list(names), position))  # type: ignore[method-assign]
    joint_map = load_joint_map("interbotix_aloha")
    with AlohaSim(SimConfig(render_images=False, end_on_success=False)) as sim:
        sim_robot = SimRobot(sim, out, lambda level, text: None, joint_map)
        start = sim_robot.reset(0)
        names, target = joint_map.to_robot(start.qpos + 0.05)
        assert sim_robot.trajectory(0, list(names)[::-1], [DT_NS], [target[::-1]], now_ns=0) is None
        sim_robot.control_tick(DT_NS)
        np.testing.assert_allclose(sim_robot.follower.command(DT_NS), start.qpos + 0.05)  # reordered, units back
        assert "unknown base" in (sim_robot.trajectory(0, [*names, "base"], [0], [np.append(target, 0)], 0) or "")
        assert "missing follower_left/waist" in (sim_robot.trajectory(0, names[1:], [0], [target[1:]], 0) or "")
    assert received[0][0] == list(joint_map.robot_names)
    assert received[0][1][6] == pytest.approx(joint_map.grippers["left_arm_gripper"].to_robot(start.qpos[6] + 0.0), abs=0.05)


def test_ticks_past_a_trajectorys_last_point_are_counted_as_missed_and_the_outcome_says_so(robot) -> None:  # type: ignore[no-untyped-def]
    sim_robot, _out, _ = robot
    sim_robot.reset(2)
    plan = plan_episode(2).actions[:10]
    assert sim_robot.trajectory(0, JOINT_NAMES, [(k + 1) * DT_NS for k in range(10)], plan, now_ns=0) is None
    for k in range(15):  # 10 points, then 5 ticks on the last one held
        sim_robot.control_tick((k + 1) * DT_NS)
    outcome = sim_robot.outcome()
    assert outcome["starved_ticks"] == 5 and outcome["ticks"] == 15 and outcome["seed"] == 2
    assert outcome["success"] is False and outcome["max_reward"] == 0
    hold = np.array(plan[-1])[None, :]
    assert sim_robot.trajectory(16 * DT_NS, JOINT_NAMES, [0], hold, now_ns=16 * DT_NS) is None  # a stop's hold
    sim_robot.control_tick(17 * DT_NS)
    assert sim_robot.outcome()["starved_ticks"] == 5  # holding on purpose is no missed step


def test_a_trajectory_stamped_before_the_reset_is_refused_and_one_after_it_followed(robot) -> None:  # type: ignore[no-untyped-def]
    sim_robot, _out, lines = robot
    sim_robot.reset(2, now_ns=100 * DT_NS)
    hold = plan_episode(2).actions[50][None, :]  # where an earlier run left the arms
    reason = sim_robot.trajectory(99 * DT_NS, JOINT_NAMES, [0], hold, now_ns=101 * DT_NS)  # a late stop's hold
    assert reason is not None and "before the scene's reset" in reason and sim_robot.counters.refused_trajectories == 1
    assert sim_robot.trajectory(100 * DT_NS, JOINT_NAMES, [DT_NS], hold, now_ns=101 * DT_NS) is None


def test_after_the_step_limit_the_camera_keeps_streaming_the_held_scene_with_fresh_stamps() -> None:
    """A robot's camera does not stop when a simulated episode's step limit is reached: a run that
    outlives it must not see its camera go stale (the policy would stop the arms)."""
    sim = AlohaSim(SimConfig(image_height=24, image_width=32, end_on_success=False, max_steps=5))
    out = Collected()
    sim_robot = SimRobot(sim, out, lambda level, text: None)
    try:
        sim_robot.reset(0)
        for tick in range(1, 9):
            sim_robot.control_tick(tick * DT_NS)
    finally:
        sim.close()
    assert sim_robot.counters.held_ticks == 3
    assert out.images[-4:] == [tick * DT_NS for tick in range(5, 9)]
