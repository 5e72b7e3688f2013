"""Shared by the frame tests: a short episode of small random joint moves (grippers kept in 0..1)."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from acorn.sim import AlohaSim
from acorn.sim.aloha import StepResult
from acorn.sim.frames import Frames


def random_steps(sim: AlohaSim, count: int, seed: int = 0) -> Iterator[StepResult]:
    """Reset ``sim`` from ``seed``, then ``count`` steps, each a small random move from the last command."""
    rng = np.random.default_rng(seed)
    command = sim.reset(seed).qpos.copy()
    for _ in range(count):
        command = command + rng.normal(0.0, 0.02, 14)
        command[[6, 13]] = np.clip(command[[6, 13]], 0.0, 1.0)
        yield sim.step(command)


def submit_each_step(sim: AlohaSim, frames: Frames, count: int = 25, seed: int = 5) -> dict[int, np.ndarray]:
    """Check that ``frames`` renders the reset's picture, then submit each of ``count`` steps' states
    (keys 0..count-1), waiting for each; the sim's own picture of each step, by key."""
    reset = sim.reset(seed)
    assert np.array_equal(frames.render(sim.frame_state()), reset.image)
    expected = {}
    for index, result in enumerate(random_steps(sim, count, seed=seed)):
        frames.submit(index, sim.frame_state())
        frames.drain()
        expected[index] = result.observation.image
    return expected
