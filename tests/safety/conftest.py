"""Synthetic references and episode records with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from acorn.safety import EpisodeRecord, TrainingReferences


def smooth_trajectories(rng: np.random.Generator, episodes: int, length: int, dim: int,
                        scale: float = 0.02) -> list[np.ndarray]:
    """Random-walk trajectories ``(length, dim)`` of different lengths (length - 3*e)."""
    return [np.cumsum(rng.normal(0.0, scale, (length - 3 * e, dim)), axis=0) for e in range(episodes)]


@pytest.fixture
def references() -> TrainingReferences:
    rng = np.random.default_rng(0)
    actions = smooth_trajectories(rng, 5, 60, 14)
    ee = [rng.normal(0.0, 0.1, (a.shape[0], 6)) for a in actions]
    return TrainingReferences.from_episodes(actions, ee, metadata={"dataset": "synthetic"})


def _make_record(rng: np.random.Generator, *, policy: str = "act", noise: str = "normal",
                seed: int = 0, success: bool = False, steps: int = 40,
                complete: bool = True) -> EpisodeRecord:
    policy_actions = np.cumsum(rng.normal(0.0, 0.03, (steps, 14)), axis=0)
    return EpisodeRecord(
        policy=policy, noise=noise, seed=seed, success=success,
        rewards=rng.integers(0, 5, steps).astype(float), policy_actions=policy_actions,
        commands=policy_actions * (1.0 + rng.normal(0, 0.05, (steps, 1))),
        ee_positions=rng.normal(0.0, 0.12, (steps, 6)), qpos=policy_actions + 0.01,
        complete=complete)


@pytest.fixture
def make_record():  # type: ignore[no-untyped-def]
    """A factory of random-walk records: ``make_record(rng, policy=, noise=, success=, steps=)``."""
    return _make_record
