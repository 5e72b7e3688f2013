"""The in-process episode loop: noise as acorn.noise.perturb, refused commands held, real sim."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
import torch

from acorn.noise import NoiseSpec, perturb
from acorn.policy.modeling_act import ACTPolicy
from acorn.policy.rollout import run_episode
from acorn.policy.runtime import ACTRuntime
from acorn.sim import AlohaSim, Observation, SimConfig
from acorn.sim.constants import START_ARM_POSE


@dataclass
class FakeObservation:
    qpos: np.ndarray
    ee_positions: np.ndarray
    image: np.ndarray | None = None


@dataclass
class FakeStep:
    observation: Observation
    reward: int
    done: bool
    success: bool


class FakeSim:
    """Records the commands it receives; done after ``length`` steps, success at step 3; a tiny frame."""

    config = SimConfig(render_images=False)  # the task the stages read

    def __init__(self, length: int = 6) -> None:
        self.length = length
        self.commands: list[np.ndarray] = []

    @property
    def episode_step(self) -> int:
        return len(self.commands)

    def _obs(self) -> Observation:
        qpos = np.concatenate([START_ARM_POSE[:7], START_ARM_POSE[8:15]])
        qpos[[6, 13]] = 0.5
        return Observation(qpos=qpos, qvel=np.zeros(14), image=np.zeros((4, 4, 3), np.uint8), ee_positions=np.zeros((2, 3)),
                           step=len(self.commands), object_pose=np.zeros(7))

    def reset(self, seed: int) -> FakeObservation:
        self.commands = []
        return self._obs()

    def step(self, action: np.ndarray) -> FakeStep:
        self.commands.append(np.asarray(action).copy())
        n = len(self.commands)
        return FakeStep(self._obs(), reward=4 if n >= 3 else 1, done=n >= self.length, success=n >= 3)


class ConstantPolicy:
    def __init__(self, action: np.ndarray) -> None:
        self.action = action
        self.resets = 0

    def reset(self) -> None:
        self.resets += 1

    def select_action(self, observation: object) -> np.ndarray:
        return self.action.copy()


def _action() -> np.ndarray:
    action = np.concatenate([START_ARM_POSE[:7], START_ARM_POSE[8:15]]).astype(np.float64)
    action[[6, 13]] = 0.5
    return action


def test_commands_are_noised_exactly_as_perturb_for_the_episode_seed() -> None:
    sim, spec = FakeSim(), NoiseSpec.parse("heavy")
    result = run_episode(sim, ConstantPolicy(_action()), spec, seed=11)  # type: ignore[arg-type]
    for k, command in enumerate(sim.commands):
        expected, event = perturb(_action(), spec, seed=11, step=k)
        if result.steps[k].refused is None:
            np.testing.assert_array_equal(command, expected)
        assert result.steps[k].noise_activated == event.activated


def test_episode_records_success_and_max_reward_and_resets_policy() -> None:
    policy = ConstantPolicy(_action())
    result = run_episode(FakeSim(length=5), policy, NoiseSpec.parse("none"), seed=0)  # type: ignore[arg-type]
    assert result.success and result.max_reward == 4 and result.num_steps == 5 and policy.resets == 1


def test_refused_command_holds_the_last_valid_one() -> None:
    action = _action()
    bad = action.copy()
    bad[0] = 100.0  # far outside the waist's range: the sim refuses it
    policy = ConstantPolicy(action)
    sim = FakeSim(length=3)

    calls = iter([action, bad, action])
    policy.select_action = lambda observation: next(calls)  # type: ignore[method-assign]
    result = run_episode(sim, policy, NoiseSpec.parse("none"), seed=0)  # type: ignore[arg-type]
    assert result.steps[1].refused is not None and "is outside" in result.steps[1].refused
    np.testing.assert_array_equal(sim.commands[1], sim.commands[0])
    np.testing.assert_array_equal(result.steps[1].command, sim.commands[0])


def test_a_policy_that_answers_nan_stops_the_episode_with_the_reason_as_the_node_would() -> None:
    from acorn.errors import SimError

    bad = _action()
    bad[0] = np.nan
    policy = ConstantPolicy(bad)
    with pytest.raises(SimError, match="stalled after 0 steps: policy inference failed at step 0.*NaN"):
        run_episode(FakeSim(length=3), policy, NoiseSpec.parse("none"), seed=0)  # type: ignore[arg-type]


def test_act_runtime_runs_a_short_episode_in_the_real_sim(make_config, stats) -> None:  # type: ignore[no-untyped-def]
    torch.manual_seed(0)
    config = make_config(image_size=(96, 128), chunk_size=4, n_action_steps=4)
    # Centre the random policy's output on a valid pose so the sim accepts it.
    stats["action"]["mean"] = _action().astype(np.float32)
    stats["action"]["std"][:] = 1e-3
    runtime = ACTRuntime(ACTPolicy(config, stats))
    with AlohaSim(SimConfig(max_steps=6)) as sim:
        result = run_episode(sim, runtime, NoiseSpec.parse("light"), seed=3)
    assert result.num_steps == 6
    assert all(step.action.shape == (14,) for step in result.steps)
    assert all(step.refused is None for step in result.steps)


def test_rendering_only_the_frames_the_queue_replans_from_gives_the_same_episode(make_config, stats) -> None:  # type: ignore[no-untyped-def]
    torch.manual_seed(0)
    config = make_config(image_size=(48, 64), chunk_size=5, n_action_steps=3)
    stats["action"]["mean"] = _action().astype(np.float32)
    stats["action"]["std"][:] = 0.05
    runtime = ACTRuntime(ACTPolicy(config, stats))
    assert runtime.image_period == 3
    results = []
    for period in (1, runtime.image_period):
        with AlohaSim(SimConfig(image_height=48, image_width=64, max_steps=10, image_period=period)) as sim:
            results.append(run_episode(sim, runtime, NoiseSpec.parse("normal"), seed=3))
    every, sparse = results
    np.testing.assert_array_equal(np.stack([s.action for s in sparse.steps]), np.stack([s.action for s in every.steps]))
    np.testing.assert_array_equal(np.stack([s.command for s in sparse.steps]), np.stack([s.command for s in every.steps]))


def test_act_runtime_chunk_has_config_shape(make_config, stats) -> None:  # type: ignore[no-untyped-def]
    torch.manual_seed(0)
    runtime = ACTRuntime(ACTPolicy(make_config(image_size=(48, 64)), stats))
    observation = FakeObservation(qpos=_action(), ee_positions=np.zeros((2, 3)),
                                  image=np.zeros((480, 640, 3), np.uint8))
    assert runtime.predict_action_chunk(observation).shape == (8, 14)
    assert runtime.select_action(observation).shape == (14,)


def test_act_runtime_without_image_says_to_enable_rendering(make_config, stats) -> None:  # type: ignore[no-untyped-def]
    from acorn.errors import ConfigError

    runtime = ACTRuntime(ACTPolicy(make_config(), stats))
    with pytest.raises(ConfigError, match="enable rendering"):
        runtime.select_action(FakeObservation(qpos=_action(), ee_positions=np.zeros((2, 3))))
