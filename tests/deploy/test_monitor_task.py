"""The monitor scores a stack's steps only against the training references of the stack's task."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from acorn.data.references import TrainingReferences
from acorn.deploy.monitor_config import load_monitor
from acorn.errors import ReferencesError


def _references(tmp_path: Path, metadata: dict[str, str]) -> Path:
    rng = np.random.default_rng(0)
    actions = [np.cumsum(rng.normal(0.0, 0.02, (30, 14)), axis=0) for _ in range(3)]
    ee = [rng.normal(0.0, 0.1, (30, 6)) for _ in range(3)]
    path = tmp_path / f"refs_{metadata.get('task', 'old')}.safetensors"
    return TrainingReferences.from_episodes(actions, ee, metadata=metadata).save(path)


def test_references_of_another_task_stop_the_monitor_with_what_to_do(tmp_path: Path) -> None:
    path = _references(tmp_path, {"task": "insertion"})
    lines: list[str] = []
    with pytest.raises(ReferencesError, match="are of task insertion, but this stack runs transfer_cube"):
        load_monitor(str(path), lambda level, text: lines.append(text), "transfer_cube")
    assert load_monitor(str(path), lambda level, text: lines.append(text), "insertion") is not None


def test_references_made_before_tasks_were_recorded_are_the_transfer_cubes(tmp_path: Path) -> None:
    path = _references(tmp_path, {})
    assert TrainingReferences.load(path).task == "transfer_cube"
    assert load_monitor(str(path), lambda level, text: None, "transfer_cube") is not None
    with pytest.raises(ReferencesError, match="task transfer_cube"):
        load_monitor(str(path), lambda level, text: None, "insertion")
