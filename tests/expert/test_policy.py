import numpy as np
import pytest

from acorn.errors import ConfigError, SimError
from acorn.expert import ExpertPolicy, plan_episode
from acorn.sim import AlohaSim, SimConfig


@pytest.fixture
def sim():
    sim = AlohaSim(SimConfig(render_images=False))
    yield sim
    sim.close()


def test_select_action_follows_the_plan_by_observation_step(sim):
    policy = ExpertPolicy()
    policy.reset(seed=0)
    observation = sim.reset(0)
    plan = plan_episode(0)
    for step in range(3):
        action = policy.select_action(observation)
        np.testing.assert_array_equal(action, plan.actions[step])
        observation = sim.step(action).observation


def test_action_chunk_has_k_rows_and_repeats_the_last_command_past_the_end(sim):
    policy = ExpertPolicy(chunk_size=7)
    policy.reset(seed=0)
    observation = sim.reset(0)
    chunk = policy.predict_action_chunk(observation)
    assert chunk.shape == (7, 14)
    plan = plan_episode(0)
    np.testing.assert_array_equal(chunk, plan.actions[:7])
    late = type(observation)(**{**observation.__dict__, "step": 398})
    tail = policy.predict_action_chunk(late, 5)
    np.testing.assert_array_equal(tail[1:], np.repeat(plan.actions[-1:], 4, axis=0))


def test_reset_without_seed_plans_from_the_first_observation_like_the_seed(sim):
    policy = ExpertPolicy()
    policy.reset()
    action = policy.select_action(sim.reset(4))
    np.testing.assert_array_equal(action, plan_episode(4).actions[0])


def test_unplanned_policy_refuses_a_mid_episode_observation(sim):
    observation = sim.reset(0)
    observation = sim.step(observation.qpos).observation
    policy = ExpertPolicy()
    with pytest.raises(SimError, match="reset"):
        policy.select_action(observation)


def test_expert_policy_closed_loop_transfers_the_cube(sim):
    policy = ExpertPolicy()
    policy.reset(seed=1)
    observation = sim.reset(1)
    success = False
    while not sim.done:
        result = sim.step(policy.select_action(observation))
        observation, success = result.observation, result.success
    assert success


@pytest.mark.parametrize("bad", [0, -1, 1.5])
def test_bad_chunk_size_raises_config_error(bad):
    with pytest.raises(ConfigError, match="chunk_size"):
        ExpertPolicy(chunk_size=bad)
