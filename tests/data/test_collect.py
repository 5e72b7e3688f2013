"""acorn collect: argument errors, and one real expert episode whose replay equals its recording."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from acorn.cli import main
from acorn.data import EpisodeDataset
from acorn.data.collect import collect
from acorn.errors import ConfigError


def test_zero_episodes_is_rejected(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="--episodes must be >= 1"):
        collect(tmp_path / "ds", episodes=0)


def test_odd_image_size_is_rejected(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="two even sizes"):
        collect(tmp_path / "ds", episodes=1, image_size=(47, 64))


def test_cli_refuses_an_existing_dataset(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "ds").mkdir()
    (tmp_path / "ds" / "file").write_text("x")
    assert main(["collect", "--episodes", "1", "--out", str(tmp_path / "ds"), "--no-progress"]) == 2
    assert "exists already, not overwriting" in capsys.readouterr().err


def test_cli_bad_arguments_exit_with_a_message(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["collect", "--episodes", "-3", "--out", str(tmp_path / "ds"), "--no-progress"]) == 2
    assert "--episodes must be >= 1" in capsys.readouterr().err


@pytest.mark.slow  # ~10 s: plans, renders and encodes a 400-step episode
def test_one_expert_episode_replays_to_its_recording(tmp_path: Path) -> None:
    from acorn.sim import AlohaSim, SimConfig

    report = collect(tmp_path / "ds", episodes=1, seed=3, image_size=(48, 64), workers=1)
    assert report.episodes == 1 and report.failed_seeds == []
    dataset = EpisodeDataset.open(tmp_path / "ds")
    meta, arrays = dataset.episodes[0], dataset.arrays(0)
    assert meta.seed == 3 and meta.success and meta.length == 400
    assert arrays.reward.max() == 4
    with AlohaSim(SimConfig(render_images=False, end_on_success=False, max_steps=400)) as sim:
        observation = sim.reset(3)
        np.testing.assert_allclose(observation.object_pose, meta.object_pose)
        qpos = [observation.qpos]
        for action in arrays.action[:-1]:
            qpos.append(sim.step(action).observation.qpos)
    # actions and states are stored as float64: the replay is bit-identical
    np.testing.assert_array_equal(np.stack(qpos), arrays.qpos)
    assert dataset.frames(0).shape == (400, 48, 64, 3)


@pytest.mark.slow  # ~10 s: plans, renders and encodes a 400-step episode
def test_an_insertion_dataset_names_its_task_and_its_references_keep_it(tmp_path: Path) -> None:
    from acorn.data.references import TrainingReferences
    from acorn.sim import sample_insertion_pose

    collect(tmp_path / "ds", episodes=1, seed=2, image_size=(48, 64), workers=1, task="insertion")
    dataset = EpisodeDataset.open(tmp_path / "ds")
    assert dataset.task == "insertion" and dataset.episodes[0].success
    np.testing.assert_array_equal(dataset.episodes[0].object_pose, sample_insertion_pose(2))
    assert TrainingReferences.from_dataset(dataset).task == "insertion"


def test_an_unknown_task_is_refused_before_any_work(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="unknown task 'peg'; the tasks are transfer_cube, insertion"):
        collect(tmp_path / "ds", episodes=1, task="peg")
    assert not (tmp_path / "ds").exists()
