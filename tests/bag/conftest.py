"""Shared fixtures of the bag tests: synthetic episode bags and the real-bag fixtures folder."""

from __future__ import annotations

from pathlib import Path

import pytest

from acorn.bag.synthetic import SyntheticEpisode, make_episode, write_episode_bag
from bag_support import METADATA, REALBAGS


@pytest.fixture
def realbags() -> Path:
    if not (REALBAGS / "README.md").exists():
        pytest.skip(f"real-bag fixtures not found at {REALBAGS} (set ACORN_REALBAGS)")
    return REALBAGS


@pytest.fixture
def episode() -> SyntheticEpisode:
    """A failed 60-step episode with seed 7."""
    return make_episode(steps=60, seed=7, success=False)


@pytest.fixture
def episode_bag(tmp_path: Path, episode: SyntheticEpisode) -> Path:
    """The episode written as a closed bag with our metadata."""
    return write_episode_bag(tmp_path / "ep_0007", episode, metadata=METADATA)
