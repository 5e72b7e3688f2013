"""The insertion task: its sampling, reward and physics against gym-aloha's own, over a whole
scripted episode (the transfer cube has the same check in test_aloha_sim.py)."""

import numpy as np
import pytest
from gym_aloha_support import step_beside_gym_aloha

from acorn.errors import ConfigError
from acorn.expert import plan_episode
from acorn.sim import TASKS, AlohaSim, SimConfig, insertion_stage, sample_insertion_pose, sample_object_pose, task_spec
from acorn.task import DEFAULT_TASK, TASK_NAMES


@pytest.fixture(scope="module")
def insertion_sim():
    sim = AlohaSim(SimConfig(task="insertion", render_images=False, end_on_success=False))
    yield sim
    sim.close()


@pytest.mark.parametrize("seed", [0, 1, 7, 12345, 2**32 - 1])
def test_peg_and_socket_poses_equal_gym_alohas_sampling(seed):
    from gym_aloha.utils import sample_insertion_pose as gym_sample

    np.testing.assert_array_equal(sample_insertion_pose(seed), np.concatenate(gym_sample(seed)))
    np.testing.assert_array_equal(sample_object_pose("insertion", seed), sample_insertion_pose(seed))


def test_the_task_table_lists_the_light_modules_task_names_with_the_default_first():
    assert tuple(TASKS) == TASK_NAMES and TASK_NAMES[0] == DEFAULT_TASK
    assert task_spec("insertion").object_pose_size == 14 and task_spec().object_pose_size == 7


@pytest.mark.parametrize("name", ["peg", "", None, "Insertion"])
def test_an_unknown_task_is_refused_with_the_known_ones(name):
    with pytest.raises(ConfigError, match="transfer_cube, insertion"):
        task_spec(name)
    with pytest.raises(ConfigError, match="SimConfig.task"):
        SimConfig(task=name)


def test_reset_places_peg_and_socket_where_the_seed_puts_them(insertion_sim):
    observation = insertion_sim.reset(4)
    np.testing.assert_array_equal(observation.object_pose, sample_insertion_pose(4))
    assert observation.object_pose.shape == (14,) and observation.qpos.shape == (14,)


@pytest.mark.parametrize(
    ("facts", "stage"),
    [
        ({}, 0),
        ({"touch_left": True}, 0),
        ({"touch_left": True, "touch_right": True, "peg_on_table": True}, 1),
        ({"touch_left": True, "touch_right": True}, 2),
        ({"touch_left": True, "touch_right": True, "peg_touches_socket": True}, 3),
        ({"peg_touches_socket": True, "socket_on_table": True, "touch_left": True, "touch_right": True}, 1),
        ({"peg_touches_socket": True}, 3),  # gym-aloha: aligned needs no grasp, only both lifted
        ({"pin_touched": True, "peg_on_table": True}, 4),
    ],
)
def test_insertion_stage_follows_gym_alohas_rules(facts, stage):
    all_facts = dict.fromkeys(
        ("touch_left", "touch_right", "peg_on_table", "socket_on_table", "peg_touches_socket", "pin_touched"), False
    )
    all_facts.update(facts)
    assert insertion_stage(**all_facts) == stage


def test_a_whole_scripted_episode_is_bit_identical_to_gym_alohas_insertion_task(insertion_sim):
    """Joint states and the reward of every step of the expert's 400 commands, on seed 0."""
    from gym_aloha.utils import sample_insertion_pose as gym_sample

    seed = 0
    ours, theirs = step_beside_gym_aloha(
        insertion_sim, "insertion", seed, np.concatenate(gym_sample(seed)), plan_episode(seed, task="insertion").actions
    )
    assert ours == theirs
    assert {1, 2, 4} <= set(ours)  # touch, both lifted, inserted (a clean insertion skips 3)
