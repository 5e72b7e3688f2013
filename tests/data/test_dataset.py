"""Dataset writer and loader on synthetic episodes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from acorn.data import EpisodeDataset
from acorn.data import format as fmt
from acorn.data.synthetic import IMAGE_SIZE, synthetic_frame, write_synthetic_dataset
from acorn.errors import DatasetError


def test_layout_is_lerobot_like(synthetic_dataset: Path) -> None:
    for relative in ("meta/info.json", "meta/episodes.jsonl", "meta/stats.json",
                     "data/chunk-000/episode_000002.parquet",
                     "videos/chunk-000/observation.images.top/episode_000002.mp4"):
        assert (synthetic_dataset / relative).is_file(), relative
    assert not (synthetic_dataset / ".staging").exists()


def test_metadata_round_trips(synthetic_dataset: Path) -> None:
    dataset = EpisodeDataset.open(synthetic_dataset)
    assert [e.length for e in dataset.episodes] == [12, 7, 9]
    assert [e.seed for e in dataset.episodes] == [0, 1, 2]
    np.testing.assert_allclose(dataset.episodes[1].object_pose, np.arange(7) * 0.1 + 1)
    assert all(e.success for e in dataset.episodes)
    assert dataset.image_size == IMAGE_SIZE and dataset.fps == 50 and dataset.num_frames == 28


def test_manifest_records_command_versions_and_failures(synthetic_dataset: Path) -> None:
    manifest = EpisodeDataset.open(synthetic_dataset).manifest
    assert manifest["command"] == "synthetic"
    assert {"acorn", "mujoco", "numpy"} <= set(manifest["versions"])
    assert manifest["attempted_episodes"] == 4
    assert manifest["failed_episodes"] == [{"seed": 3, "reason": "synthetic failure"}]


def test_episode_arrays_equal_what_was_written(synthetic_dataset: Path) -> None:
    arrays = EpisodeDataset.open(synthetic_dataset).arrays(1)
    np.testing.assert_array_equal(arrays.action[:, 3], 100 + np.arange(7))
    np.testing.assert_array_equal(arrays.qpos[:, 0], 100.5 + np.arange(7))
    np.testing.assert_allclose(arrays.ee_positions[:, 5], (100 + np.arange(7)) * 0.01, rtol=1e-6)
    np.testing.assert_array_equal(arrays.reward, [0, 1, 2, 3, 4, 4, 4])
    assert arrays.success.tolist() == [False] * 6 + [True]


def test_decoded_frames_are_close_to_the_recorded_ones(synthetic_dataset: Path) -> None:
    frames = EpisodeDataset.open(synthetic_dataset).frames(0)
    assert frames.shape == (12, *IMAGE_SIZE, 3) and frames.dtype == np.uint8
    original = np.stack([synthetic_frame(0, t) for t in range(12)]).astype(int)
    # lossy H.264 (crf 18): small mean error
    assert np.abs(frames.astype(int) - original).mean() < 3.0


def test_stats_have_the_documented_shapes(synthetic_dataset: Path) -> None:
    stats = EpisodeDataset.open(synthetic_dataset).stats
    assert stats[fmt.STATE]["mean"].shape == (14,) and stats[fmt.ACTION]["std"].dtype == np.float32
    actions = np.concatenate([np.arange(12), 100 + np.arange(7), 200 + np.arange(9)])
    np.testing.assert_allclose(stats[fmt.ACTION]["mean"], actions.mean(), rtol=1e-6)
    np.testing.assert_allclose(stats[fmt.ACTION]["std"], actions.std(), rtol=1e-5)
    image = stats[fmt.IMAGE_TOP]
    assert image["mean"].shape == (3, 1, 1) and image["std"].shape == (3, 1, 1)
    assert 0.0 <= image["mean"].min() and image["mean"].max() <= 1.0


def test_existing_dataset_is_not_overwritten(synthetic_dataset: Path) -> None:
    with pytest.raises(DatasetError, match="exists already, not overwriting"):
        write_synthetic_dataset(synthetic_dataset, [3])


def test_overwrite_replaces_an_existing_dataset(synthetic_dataset: Path) -> None:
    write_synthetic_dataset(synthetic_dataset, [5], overwrite=True)
    assert [e.length for e in EpisodeDataset.open(synthetic_dataset).episodes] == [5]


def test_overwrite_refuses_a_folder_that_is_not_a_dataset(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("keep me")
    with pytest.raises(DatasetError, match="holds no acorn dataset"):
        write_synthetic_dataset(tmp_path, [3], overwrite=True)
    assert (tmp_path / "notes.txt").is_file()


def test_missing_dataset_folder_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="does not exist"):
        EpisodeDataset.open(tmp_path / "nowhere")


def test_interrupted_write_without_info_is_refused(synthetic_dataset: Path) -> None:
    (synthetic_dataset / "meta" / "info.json").unlink()
    with pytest.raises(DatasetError, match=r"info\.json is missing"):
        EpisodeDataset.open(synthetic_dataset)


def test_unknown_format_version_is_refused(synthetic_dataset: Path) -> None:
    info_path = synthetic_dataset / "meta" / "info.json"
    info = json.loads(info_path.read_text())
    info["format_version"] = 99
    info_path.write_text(json.dumps(info))
    with pytest.raises(DatasetError, match="unknown format version 99"):
        EpisodeDataset.open(synthetic_dataset)


def test_corrupt_episodes_file_names_file_and_line(synthetic_dataset: Path) -> None:
    path = synthetic_dataset / "meta" / "episodes.jsonl"
    path.write_text(path.read_text().replace('"seed"', '"sed"', 1))
    with pytest.raises(DatasetError, match=r"episodes\.jsonl line 1 is corrupt"):
        EpisodeDataset.open(synthetic_dataset)


def test_missing_parquet_file_is_named(synthetic_dataset: Path) -> None:
    (synthetic_dataset / "data/chunk-000/episode_000001.parquet").unlink()
    with pytest.raises(DatasetError, match=r"episode_000001\.parquet is missing"):
        EpisodeDataset.open(synthetic_dataset)


def test_corrupt_parquet_file_is_named(synthetic_dataset: Path) -> None:
    (synthetic_dataset / "data/chunk-000/episode_000001.parquet").write_bytes(b"not parquet")
    dataset = EpisodeDataset.open(synthetic_dataset)
    with pytest.raises(DatasetError, match=r"episode_000001\.parquet is corrupt"):
        dataset.arrays(1)


def test_corrupt_video_file_is_named(synthetic_dataset: Path) -> None:
    (synthetic_dataset / "videos/chunk-000/observation.images.top/episode_000000.mp4").write_bytes(b"\0" * 64)
    dataset = EpisodeDataset.open(synthetic_dataset)
    with pytest.raises(DatasetError, match=r"episode_000000\.mp4 cannot be decoded"):
        dataset.frames(0)


def test_image_stats_equal_the_pixel_statistics_of_the_frames(tmp_path: Path) -> None:
    root = write_synthetic_dataset(tmp_path / "ds", [6])
    frames = np.stack([synthetic_frame(0, t) for t in range(6)])  # (T, H, W, 3)
    grid = frames[:, ::4, ::4].reshape(-1, 3) / 255.0
    image = EpisodeDataset.open(root).stats[fmt.IMAGE_TOP]
    np.testing.assert_allclose(image["mean"].reshape(3), grid.mean(axis=0), rtol=1e-6)
    np.testing.assert_allclose(image["std"].reshape(3), grid.std(axis=0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(image["max"].reshape(3), grid.max(axis=0), rtol=1e-6)
