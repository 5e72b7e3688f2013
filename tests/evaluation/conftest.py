"""Shared helpers of the evaluation tests: synthetic episode bags laid out as a sweep writes them."""

from __future__ import annotations

from pathlib import Path

import pytest

from acorn.bag.synthetic import make_episode, write_episode_bag
from acorn.evaluation.plan import bag_folder


def write_sweep_bag(out: Path, label: str, noise: str, seed: int, *, steps: int = 30, success: bool = True,
                    episode_id: int = 0) -> Path:
    """A closed synthetic bag of one episode where the sweep keeps it (the monitor's name)."""
    folder = bag_folder(out, label, noise)
    folder.mkdir(parents=True, exist_ok=True)
    episode = make_episode(steps=steps, seed=seed, success=success)
    path = folder / f"{label}_{noise}_seed{seed}_ep{episode_id:04d}"
    return write_episode_bag(path, episode, metadata={"policy": label, "noise": noise, "seed": str(seed)})


def cut_bag(bag: Path, fraction: float = 0.6) -> Path:
    """Make ``bag`` look like a killed run's: MCAP cut short, no metadata.yaml."""
    (mcap,) = bag.glob("*.mcap")
    data = mcap.read_bytes()
    mcap.write_bytes(data[: int(len(data) * fraction)])
    (bag / "metadata.yaml").unlink()
    return bag


@pytest.fixture
def sweep_bag():
    return write_sweep_bag
