"""`acorn export DATASET --lerobot OUT` writes LeRobot dataset format v3.0, and acorn reads it back."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from acorn.cli import main
from acorn.data.dataset import EpisodeDataset
from acorn.data.lerobot_v3 import TASK, LeRobotV3Dataset, export_lerobot_dataset
from acorn.errors import DatasetError

V3_FILES = ["data/chunk-000/file-000.parquet", "meta/episodes/chunk-000/file-000.parquet", "meta/info.json",
            "meta/stats.json", "meta/tasks.parquet", "videos/observation.images.top/chunk-000/file-000.mp4"]


@pytest.fixture
def exported(synthetic_dataset: Path, tmp_path: Path) -> Path:
    assert main(["export", str(synthetic_dataset), "--lerobot", str(tmp_path / "v3")]) == 0
    return tmp_path / "v3"


def test_export_writes_the_v3_layout_and_nothing_else(exported: Path) -> None:
    assert sorted(str(p.relative_to(exported)) for p in exported.rglob("*") if p.is_file()) == V3_FILES


def test_info_describes_every_parquet_column_and_the_video(exported: Path) -> None:
    info = json.loads((exported / "meta/info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 50
    assert (info["total_episodes"], info["total_frames"], info["total_tasks"]) == (3, 28, 1)
    assert info["splits"] == {"train": "0:3"}
    data = pq.read_table(exported / "data/chunk-000/file-000.parquet")
    video = {k for k, f in info["features"].items() if f["dtype"] == "video"}
    assert video == {"observation.images.top"}
    assert set(data.column_names) == set(info["features"]) - video
    assert data.schema.field("observation.state").type.list_size == 14
    assert str(data.schema.field("action").type.value_type) == "float"  # float32, LeRobot's dtype
    assert data.column("index").to_pylist() == list(range(28))


def test_episode_rows_give_each_episode_its_rows_and_video_span(exported: Path) -> None:
    rows = pq.read_table(exported / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    assert [(r["dataset_from_index"], r["dataset_to_index"]) for r in rows] == [(0, 12), (12, 19), (19, 28)]
    spans = [r[f"videos/observation.images.top/{end}_timestamp"] for r in rows for end in ("from", "to")]
    assert spans == pytest.approx([0.0, 0.24, 0.24, 0.38, 0.38, 0.56])  # frame index / fps
    assert [r["tasks"] for r in rows] == [[TASK]] * 3 and [r["seed"] for r in rows] == [0, 1, 2]


def test_tasks_parquet_carries_the_task_as_pandas_index(exported: Path) -> None:
    table = pq.read_table(exported / "meta/tasks.parquet")
    assert json.loads(table.schema.metadata[b"pandas"])["index_columns"] == ["__index_level_0__"]
    assert table.to_pylist() == [{"task_index": 0, "__index_level_0__": TASK}]


def test_v3_reads_back_as_the_same_episodes_float32_rounded_and_the_same_frames(
        synthetic_dataset: Path, exported: Path) -> None:
    ours, v3 = EpisodeDataset.open(synthetic_dataset), EpisodeDataset.open(exported)
    assert isinstance(v3, LeRobotV3Dataset)
    assert (v3.fps, v3.image_size, len(v3)) == (ours.fps, ours.image_size, len(ours))
    for a, b in zip(ours.episodes, v3.episodes, strict=True):
        assert (a.seed, a.success, a.length) == (b.seed, b.success, b.length)
        np.testing.assert_array_equal(a.object_pose, b.object_pose)
        x, y = ours.arrays(a.index), v3.arrays(b.index)
        for field in ("qpos", "qvel", "action", "ee_positions"):
            np.testing.assert_array_equal(getattr(x, field).astype(np.float32), getattr(y, field))
        np.testing.assert_array_equal(x.reward, y.reward)
        np.testing.assert_array_equal(x.success, y.success)
        np.testing.assert_array_equal(ours.frames(a.index), v3.frames(b.index))  # packets copied, not re-encoded
    for key in ("observation.state", "action", "observation.images.top"):
        np.testing.assert_array_equal(ours.stats[key]["mean"], v3.stats[key]["mean"])


def test_training_data_from_v3_equals_training_data_from_ours(synthetic_dataset: Path, exported: Path) -> None:
    from acorn.policy.training import open_dataset

    ours, v3 = open_dataset(synthetic_dataset), open_dataset(exported)
    assert v3.num_episodes == ours.num_episodes == 3
    a = ours.make_samples([1, 2], 4, (24, 32))
    b = v3.make_samples([1, 2], 4, (24, 32))
    assert len(a) == len(b) == 16
    for i in (0, 6, 15):
        for key in ("observation.state", "observation.images.top", "action", "action_is_pad"):
            assert (a[i][key] == b[i][key]).all(), (i, key)


def test_a_v3_dataset_without_acorns_extra_columns_reads_them_as_nan(exported: Path) -> None:
    info_path, data_path = exported / "meta/info.json", exported / "data/chunk-000/file-000.parquet"
    info = json.loads(info_path.read_text())
    for key in ("observation.velocity", "observation.ee_positions", "next.reward", "next.success"):
        del info["features"][key]
    info_path.write_text(json.dumps(info))
    pq.write_table(pq.read_table(data_path).select([k for k in info["features"] if k != "observation.images.top"]),
                   data_path)
    dataset = EpisodeDataset.open(exported)
    arrays = dataset.arrays(0)
    assert arrays.qpos.shape == (12, 14) and not np.isnan(arrays.qpos).any()
    assert np.isnan(arrays.qvel).all() and np.isnan(arrays.ee_positions).all() and not arrays.success.any()


def test_export_refuses_an_existing_folder_and_leaves_it_alone(synthetic_dataset: Path, tmp_path: Path) -> None:
    (tmp_path / "v3").mkdir()
    (tmp_path / "v3" / "keep.txt").write_text("mine")
    with pytest.raises(DatasetError, match="exists already, not overwriting"):
        export_lerobot_dataset(EpisodeDataset.open(synthetic_dataset), tmp_path / "v3")
    assert [p.name for p in (tmp_path / "v3").iterdir()] == ["keep.txt"]


def test_v3_without_the_camera_video_is_refused_with_the_reason(exported: Path) -> None:
    info_path = exported / "meta/info.json"
    info = json.loads(info_path.read_text())
    del info["features"]["observation.images.top"]
    info_path.write_text(json.dumps(info))
    with pytest.raises(DatasetError, match="lacks \\['observation.images.top'\\]"):
        EpisodeDataset.open(exported)
