import numpy as np
import pytest

from acorn.errors import ConfigError
from acorn.expert import plan_episode, plan_from_object_pose, replay_plan
from acorn.sim import AlohaSim, SimConfig, sample_cube_pose, validate_command

QUICK_SEEDS = [0, 1, 2, 3, 4]


def test_plan_has_one_valid_command_per_step():
    plan = plan_episode(0)
    assert plan.actions.shape == (400, 14)
    assert plan.mocap_joint_positions.shape == (401, 14)
    assert all(validate_command(action) is None for action in plan.actions)


def test_planning_is_a_pure_function_of_the_seed():
    cached = plan_episode(1)
    fresh = plan_from_object_pose(sample_cube_pose(1))
    np.testing.assert_array_equal(cached.actions, fresh.actions)
    assert not np.array_equal(plan_episode(2).actions, cached.actions)


def test_recorded_grippers_are_the_commanded_normalised_values():
    actions = plan_episode(0).actions
    assert actions[0, 13] == 0.0  # right starts closed
    assert actions[130, 13] == pytest.approx(1.0)  # open while going down
    assert actions[170, 13] == pytest.approx(0.0)  # closed on the cube


@pytest.mark.parametrize("seed", QUICK_SEEDS)
def test_replayed_expert_succeeds(seed):
    replay = replay_plan(plan_episode(seed), seed)
    assert replay.success and replay.max_reward == 4


def test_replay_follows_the_recorded_joint_trajectory():
    plan = plan_episode(0)
    replay = replay_plan(plan, 0)
    deviation = np.abs(replay.joint_positions - plan.mocap_joint_positions)  # (401, 14)
    arm = np.delete(deviation, [6, 13], axis=1)
    assert arm.max() < 0.1  # [rad]
    assert arm.mean() < 0.02


def test_replaying_a_plan_twice_gives_identical_observations():
    plan = plan_episode(3)
    first = replay_plan(plan, 3, keep_observations=True)
    second = replay_plan(plan, 3, keep_observations=True)
    np.testing.assert_array_equal(first.joint_positions, second.joint_positions)
    np.testing.assert_array_equal(first.rewards, second.rewards)
    np.testing.assert_array_equal(first.observations[-1].object_pose, second.observations[-1].object_pose)


def test_replay_in_a_sim_that_ends_on_success_stops_at_the_first_reward_4():
    sim = AlohaSim(SimConfig(render_images=False))
    replay = replay_plan(plan_episode(0), 0, sim)
    assert replay.success and replay.rewards[-1] == 4 and (replay.rewards[:-1] < 4).all()


def test_replay_with_the_wrong_seed_is_refused():
    with pytest.raises(ConfigError, match="seed 5"):
        replay_plan(plan_episode(0), 5)


@pytest.mark.parametrize("steps", [0, -3, 2.5])
def test_non_positive_plan_length_raises_config_error(steps):
    with pytest.raises(ConfigError, match="steps"):
        plan_episode(0, steps)
