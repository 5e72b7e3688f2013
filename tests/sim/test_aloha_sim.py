import numpy as np
import pytest
from gym_aloha_support import step_beside_gym_aloha

from acorn.errors import SimError
from acorn.sim import AlohaSim, SimConfig, sample_cube_pose


def wiggle_commands(start_qpos: np.ndarray, steps: int, seed: int = 0) -> np.ndarray:
    """``(steps, 14)`` small random commands around the start pose."""
    rng = np.random.default_rng(seed)
    return start_qpos + rng.normal(0.0, 0.05, size=(steps, 14))


def run_episode(sim: AlohaSim, seed: int, commands: np.ndarray) -> list:
    observations = [sim.reset(seed)]
    for command in commands:
        observations.append(sim.step(command).observation)
    return observations


def test_trajectory_is_bit_identical_to_gym_alohas_dm_control_task(state_sim):
    start = state_sim.reset(3).qpos
    ours, theirs = step_beside_gym_aloha(state_sim, "transfer_cube", 3, sample_cube_pose(3), wiggle_commands(start, 30))
    assert ours == theirs


def test_same_seed_and_commands_give_bit_identical_trajectory_and_images():
    config = SimConfig(image_height=48, image_width=64)
    with AlohaSim(config) as first, AlohaSim(config) as second:
        commands = wiggle_commands(first.reset(5).qpos, 20)
        a = run_episode(first, 5, commands)
        b = run_episode(second, 5, commands)
    for obs_a, obs_b in zip(a, b, strict=True):
        np.testing.assert_array_equal(obs_a.qpos, obs_b.qpos)
        np.testing.assert_array_equal(obs_a.qvel, obs_b.qvel)
        np.testing.assert_array_equal(obs_a.object_pose, obs_b.object_pose)
        np.testing.assert_array_equal(obs_a.ee_positions, obs_b.ee_positions)
        np.testing.assert_array_equal(obs_a.image, obs_b.image)


def test_reset_with_the_same_seed_restarts_the_identical_episode(state_sim):
    commands = wiggle_commands(state_sim.reset(2).qpos, 15)
    first = run_episode(state_sim, 2, commands)
    second = run_episode(state_sim, 2, commands)
    np.testing.assert_array_equal(first[-1].qpos, second[-1].qpos)
    np.testing.assert_array_equal(first[-1].object_pose, second[-1].object_pose)


def test_reset_places_the_cube_at_the_seeds_pose_and_arms_at_start(state_sim):
    observation = state_sim.reset(11)
    np.testing.assert_array_equal(observation.object_pose, sample_cube_pose(11))
    assert observation.step == 0 and state_sim.episode_step == 0
    np.testing.assert_array_equal(observation.qpos[[0, 1, 2, 4]], [0.0, -0.96, 1.16, -0.3])
    assert observation.qpos.shape == observation.qvel.shape == (14,)


def test_end_effector_positions_are_the_gripper_links_at_the_start_pose(state_sim):
    observation = state_sim.reset(0)
    # gym-aloha's mocap start positions, measured there as the gripper_link positions.
    np.testing.assert_allclose(
        observation.ee_positions, [[-0.31718881, 0.5, 0.29525084], [0.31718881, 0.49999888, 0.29525084]], atol=1e-5
    )


def test_default_observation_image_is_480_by_640_rgb_uint8():
    with AlohaSim() as sim:
        image = sim.reset(0).image
    assert image.shape == (480, 640, 3) and image.dtype == np.uint8
    assert image.std() > 10  # an actual scene, not a blank buffer


@pytest.mark.parametrize("quality", ["fast", "original"])
def test_configured_resolution_and_quality_render_that_shape(quality):
    with AlohaSim(SimConfig(image_height=120, image_width=160, render_quality=quality)) as sim:
        image = sim.reset(0).image
    assert image.shape == (120, 160, 3) and image.dtype == np.uint8


def test_resolution_beyond_the_models_offscreen_buffer_renders():
    with AlohaSim(SimConfig(image_height=720, image_width=960)) as sim:
        assert sim.reset(0).image.shape == (720, 960, 3)


def test_render_images_false_gives_no_image(state_sim):
    assert state_sim.reset(0).image is None


def test_image_period_renders_only_the_multiples_of_it_and_the_same_frames():
    every = AlohaSim(SimConfig(image_height=48, image_width=64))
    sparse = AlohaSim(SimConfig(image_height=48, image_width=64, image_period=3))
    hold = every.reset(0).qpos
    assert sparse.reset(0).image is not None  # step 0 always has its frame
    for step in range(1, 8):
        frame, maybe = every.step(hold).observation, sparse.step(hold).observation
        if step % 3 == 0:
            np.testing.assert_array_equal(maybe.image, frame.image)
        else:
            assert maybe.image is None
        np.testing.assert_array_equal(maybe.qpos, frame.qpos)
    every.close()
    sparse.close()


def test_episode_ends_after_max_steps():
    sim = AlohaSim(SimConfig(max_steps=3, render_images=False))
    hold = sim.reset(0).qpos
    results = [sim.step(hold) for _ in range(3)]
    assert [r.done for r in results] == [False, False, True]
    assert results[-1].observation.step == 3
    with pytest.raises(SimError, match="reset"):
        sim.step(hold)


def test_step_before_reset_raises(state_sim):
    with pytest.raises(SimError, match="reset"):
        state_sim.step(np.zeros(14))


def test_step_with_a_refused_command_raises_with_the_reason(state_sim):
    command = state_sim.reset(0).qpos.copy()
    command[3] = np.nan
    with pytest.raises(SimError, match="left_arm_forearm_roll"):
        state_sim.step(command)


def test_max_reward_is_4(state_sim):
    assert state_sim.max_reward == 4
