"""The in-process loop drives the nodes' stages: the same episode whatever order an observation's
inputs arrive in (as over DDS), and the same as the paper's loop written out plainly."""

from __future__ import annotations

import random
from collections.abc import Callable, Sequence

import numpy as np
import pytest
import torch

from acorn.expert.policy import ExpertPolicy
from acorn.noise import NoiseSpec, perturb
from acorn.policy.modeling_act import ACTPolicy
from acorn.policy.rollout import EpisodeResult, run_episode
from acorn.policy.runtime import ACTRuntime
from acorn.sim import AlohaSim, SimConfig, validate_command
from acorn.sim.constants import START_ARM_POSE

Deliveries = list[Callable[[], None]]


def _reversed(deliveries: Deliveries) -> Sequence[Callable[[], None]]:
    return deliveries[::-1]


def _shuffled(seed: int) -> Callable[[Deliveries], Sequence[Callable[[], None]]]:
    rng = random.Random(seed)

    def order(deliveries: Deliveries) -> Sequence[Callable[[], None]]:
        out = list(deliveries)
        rng.shuffle(out)
        return out

    return order


ORDERS = {"reversed": _reversed, "shuffled 1": _shuffled(1), "shuffled 2": _shuffled(2)}


def _columns(result: EpisodeResult) -> dict[str, np.ndarray]:
    steps = result.steps
    return {
        "action": np.stack([s.action for s in steps]), "command": np.stack([s.command for s in steps]),
        "beta": np.array([s.beta for s in steps]), "activated": np.array([s.noise_activated for s in steps]),
        "reward": np.array([s.reward for s in steps]), "ee": np.stack([s.ee_positions for s in steps]),
        "step": np.array([s.step for s in steps]),
    }


def _assert_same(a: EpisodeResult, b: EpisodeResult) -> None:
    assert (a.num_steps, a.success, a.max_reward) == (b.num_steps, b.success, b.max_reward)
    for name, column in _columns(a).items():
        np.testing.assert_array_equal(column, _columns(b)[name], err_msg=name)


@pytest.fixture
def act_runtime(make_config, stats) -> ACTRuntime:  # type: ignore[no-untyped-def]
    torch.manual_seed(0)
    config = make_config(image_size=(48, 64), chunk_size=5, n_action_steps=3)
    action = np.concatenate([START_ARM_POSE[:7], START_ARM_POSE[8:15]]).astype(np.float32)
    action[[6, 13]] = 0.5
    stats["action"]["mean"] = action  # a random policy centred on a valid pose
    stats["action"]["std"][:] = 0.05
    return ACTRuntime(ACTPolicy(config, stats))


def _plain_act_loop(sim: AlohaSim, runtime: ACTRuntime, spec: NoiseSpec, seed: int) -> EpisodeResult:
    """The loop of the paper's evaluation written out: a chunk every n_action_steps, noise, hold."""
    from acorn.policy.rollout import StepRecord

    observation = sim.reset(seed)
    held = observation.qpos.copy()
    result = EpisodeResult(seed=seed, noise=spec.name)
    n = runtime.config.n_action_steps
    chunk, step = None, 0
    while True:
        if step % n == 0:
            chunk = runtime.predict_action_chunk(observation)  # (k, 14)
        assert chunk is not None
        action = chunk[step % n]
        noised, event = perturb(action, spec, seed=seed, step=step)
        refused = validate_command(noised)
        held = held if refused is not None else noised
        outcome = sim.step(held)
        observation = outcome.observation
        result.steps.append(StepRecord(step, action, held.copy(), event.activated, event.beta, refused,
                                       int(outcome.reward), bool(outcome.success), observation.ee_positions.copy(), 0.0))
        result.max_reward = max(result.max_reward, int(outcome.reward))
        result.success = result.success or bool(outcome.success)
        step += 1
        if outcome.done:
            return result


def test_act_episode_is_the_same_for_every_arrival_order_and_equals_the_plain_loop(act_runtime: ACTRuntime) -> None:
    spec = NoiseSpec.parse("heavy")
    config = SimConfig(image_height=48, image_width=64, max_steps=24, image_period=act_runtime.image_period)
    with AlohaSim(config) as sim:
        published = run_episode(sim, act_runtime, spec, seed=5)
        others = {name: run_episode(sim, act_runtime, spec, seed=5, order=order) for name, order in ORDERS.items()}
        plain = _plain_act_loop(sim, act_runtime, spec, seed=5)
    assert published.num_steps == 24 and any(s.noise_activated for s in published.steps)
    for name, result in others.items():
        try:
            _assert_same(result, published)
        except AssertionError as error:
            raise AssertionError(f"order {name}: {error}") from None
    _assert_same(plain, published)


def test_expert_episode_through_the_stages_equals_the_expert_in_the_sim_and_any_order() -> None:
    """The policy stage gives the expert the cube's start pose from the seed, as the node does."""
    spec = NoiseSpec.parse("normal")
    with AlohaSim(SimConfig(image_height=24, image_width=32, max_steps=60)) as sim:
        published = run_episode(sim, ExpertPolicy(), spec, seed=9)
        shuffled = run_episode(sim, ExpertPolicy(), spec, seed=9, order=_shuffled(3))
        expert, actions = ExpertPolicy(), []
        observation = sim.reset(9)
        held = observation.qpos.copy()
        expert.reset(seed=9)
        for step in range(published.num_steps):
            action = expert.select_action(observation)
            actions.append(action)
            noised, _ = perturb(action, spec, seed=9, step=step)
            held = noised if validate_command(noised) is None else held
            observation = sim.step(held).observation
    _assert_same(shuffled, published)
    np.testing.assert_array_equal(np.stack(actions), _columns(published)["action"])
