"""RunNoise and RunSteps on hand-made messages: the rules their docstrings state."""

from __future__ import annotations

import numpy as np

from acorn.noise import NoiseSpec, perturb_points
from acorn.payloads import EpisodeEvent
from acorn.robot import load_joint_map
from acorn.robot.policy_run import START_POSE
from acorn.robot.run_noise import RobotPlan, RunNoise
from acorn.robot.run_steps import RunSteps
from acorn.sim.constants import DT_NS
from acorn.sim.kinematics import EndEffectors

MAP = load_joint_map("interbotix_aloha")
START = 1_000 * DT_NS


def _values(event: EpisodeEvent) -> dict[str, str]:
    return {key: str(value) for key, value in event.values().items()}


def _plan(stamp_ns: int, steps: int = 4, times: list[int] | None = None) -> RobotPlan:
    _names, robot = MAP.to_robot(np.tile(START_POSE, (steps, 1)) + 0.01 * np.arange(steps)[:, None])
    order = list(MAP.robot_names)[::-1]  # another order than the map's, as a robot may send it
    columns = [list(MAP.robot_names).index(name) for name in order]
    return RobotPlan(stamp_ns, order, times or [(i + 1) * DT_NS for i in range(steps)], robot[:, columns])


def test_the_noise_of_a_plan_waits_for_its_run_and_a_hold_is_never_perturbed() -> None:
    sent: list[tuple[RobotPlan, np.ndarray | None]] = []
    noise = RunNoise(NoiseSpec.custom(1.0, 0.5), MAP, lambda plan, noised: sent.append((plan, noised)), lambda *a: None)
    early = _plan(START + 3 * DT_NS)
    noise.plan(early)
    assert sent == []  # its run's start has not come: it waits
    noise.run_event(_values(EpisodeEvent("start", 0, 7)), START)
    assert len(sent) == 1 and sent[0][1] is not None
    policy = np.stack([MAP.to_policy(early.names, row) for row in early.points])
    expected, _ = perturb_points(policy, NoiseSpec.custom(1.0, 0.5), seed=7, first_step=3)
    got = np.stack([MAP.to_policy(early.names, row) for row in sent[0][1]])
    np.testing.assert_allclose(got, expected, atol=1e-12)  # each point with the noise of its own step
    noise.plan(_plan(START + 5 * DT_NS, steps=1, times=[0]))  # a stop's hold
    assert sent[-1][1] is None
    noise.run_event(_values(EpisodeEvent("end", 0, 7, steps=9, reason="stopped")), START + 9 * DT_NS)
    noise.plan(_plan(START + 12 * DT_NS))  # after its run: on, unchanged
    assert sent[-1][1] is None and noise.noised == 1 and noise.unchanged == 2


def test_run_steps_sample_the_newest_plan_at_each_steps_due_time_and_count_late_ones() -> None:
    steps = RunSteps(MAP, EndEffectors(), settle_ns=2 * DT_NS)
    steps.start(START)
    plan = _plan(START)
    steps.plan(plan.stamp_ns, plan.names, plan.times_ns, plan.points)
    for k in range(6):
        _names, robot = MAP.to_robot(START_POSE)
        steps.joint_state(START + k * DT_NS + 1_000, MAP.robot_names, robot)  # stamps a little off the grid
    rows = steps.settled()
    assert [row.step for row in rows] == [0, 1, 2, 3]  # step 4 and 5 wait for a joint state 2 steps newer
    policy = np.stack([MAP.to_policy(plan.names, row) for row in plan.points])
    np.testing.assert_allclose(rows[1].policy_action, policy[1] + (policy[2] - policy[1]) * 1_000 / DT_NS, atol=1e-9)
    assert np.isnan(rows[0].command).all()  # no trajectory to the controller heard yet
    steps.plan(START + 2 * DT_NS, plan.names, plan.times_ns, plan.points)  # a plan for a step already out
    assert steps.late_plans == 1
    assert [row.step for row in steps.flush(5)] == [4]  # the end's count: steps 0 ... 4
