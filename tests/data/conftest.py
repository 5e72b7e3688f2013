"""Synthetic datasets written through the real writer (no simulator needed)."""

from __future__ import annotations

from pathlib import Path

import pytest

from acorn.data.synthetic import write_synthetic_dataset


@pytest.fixture
def synthetic_dataset(tmp_path: Path) -> Path:
    """Three episodes of 12, 7 and 9 steps (seeds 0, 1, 2) and one noted failure (seed 3)."""
    return write_synthetic_dataset(tmp_path / "ds", [12, 7, 9])
