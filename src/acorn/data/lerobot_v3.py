"""LeRobot dataset format v3.0 (lerobot 0.4): write one from an acorn dataset, read one for training.

Layout (LeRobot's ``lerobot.datasets.utils`` names; every episode in one file of each kind)::

    meta/info.json          codebase_version "v3.0", fps, features, totals, path templates
    meta/stats.json         mean/std/min/max/count per numeric feature (image: (3, 1, 1) in [0, 1])
    meta/tasks.parquet      the one task; pandas index = task text, column task_index
    meta/episodes/chunk-000/file-000.parquet   one row per episode: length, data/video file and
                            its frame range (dataset_from_index/to_index, videos/<key>/from_timestamp/
                            to_timestamp), plus acorn's seed, object_pose and success
    data/chunk-000/file-000.parquet            one row per control step, every episode
    videos/observation.images.top/chunk-000/file-000.mp4   every episode's frames, in order

Vectors are float32 in v3 (LeRobot's dtype; its policies take float32 batches), where an acorn
dataset keeps float64 for bit-exact replay: a v3 copy is for training, not for replay. Videos are
copied packet by packet (no second lossy encoding). The columns LeRobot does not know
(``observation.velocity``, ``observation.ee_positions``, ``next.reward``, ``next.success``) are
kept as ordinary features.

:class:`LeRobotV3Dataset` reads such a folder as an :class:`EpisodeDataset`, so ``acorn train``
takes either format. A v3 dataset written by LeRobot needs ``observation.state``, ``action`` and
the ``observation.images.top`` video; columns it lacks read as NaN (success as False).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Final

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from acorn.data import format as fmt
from acorn.data.dataset import EpisodeArrays, EpisodeDataset, EpisodeMeta, read_json
from acorn.data.video import concatenate_videos, read_frame_range
from acorn.errors import DatasetError
from acorn.staging import new_folder

CODEBASE_VERSION: Final = "v3.0"
#: LeRobot's task text of each ALOHA task (its datasets name a task in words).
TASK_TEXTS: Final[dict[str, str]] = {
    "transfer_cube": "Pick up the cube with the right arm and transfer it to the left arm.",
    "insertion": "Pick up the socket with the left arm and the peg with the right arm, and insert the peg.",
}
TASK: Final = TASK_TEXTS["transfer_cube"]
FILE: Final = "chunk-000/file-000"
DATA_PATH: Final = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH: Final = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
TASKS_PATH: Final = Path("meta/tasks.parquet")
EPISODES_DIR: Final = Path("meta/episodes")
_VIDEO = f"videos/{fmt.IMAGE_TOP}"
# acorn columns -> EpisodeArrays fields; state and action are required, the rest optional
_ARRAYS: Final = {fmt.STATE: "qpos", fmt.VELOCITY: "qvel", fmt.ACTION: "action", fmt.EE_POSITIONS: "ee_positions"}


def is_lerobot_v3(info: Any) -> bool:
    return isinstance(info, dict) and info.get("codebase_version") == CODEBASE_VERSION


def _features(image_size: tuple[int, int], fps: int) -> dict[str, Any]:
    height, width = image_size
    scalar = {"shape": [1], "names": None}
    return {
        **{key: {"dtype": "float32", "shape": [size], "names": None} for key, size in fmt.VECTOR_FEATURES.items()},
        fmt.REWARD: {"dtype": "float32", **scalar},
        fmt.SUCCESS: {"dtype": "bool", **scalar},
        fmt.IMAGE_TOP: {
            "dtype": "video", "shape": [height, width, 3], "names": ["height", "width", "channels"],
            "info": {"video.height": height, "video.width": width, "video.codec": "h264",
                     "video.pix_fmt": "yuv420p", "video.is_depth_map": False, "video.fps": fps,
                     "video.channels": 3, "has_audio": False},
        },
        "timestamp": {"dtype": "float32", **scalar},
        "frame_index": {"dtype": "int64", **scalar},
        "episode_index": {"dtype": "int64", **scalar},
        "index": {"dtype": "int64", **scalar},
        "task_index": {"dtype": "int64", **scalar},
    }


def _float32_vectors(rows: np.ndarray) -> pa.FixedSizeListArray:
    values = np.ascontiguousarray(rows, dtype=np.float32)  # (T, D)
    return pa.FixedSizeListArray.from_arrays(pa.array(values.reshape(-1)), values.shape[1])


def _tasks_table(text: str) -> pa.Table:
    # what pandas' to_parquet writes for DataFrame({"task_index": [0]}, index=[TASK]): LeRobot
    # reads the task text back as the index
    pandas = {"index_columns": ["__index_level_0__"], "column_indexes": [],
              "columns": [{"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
                           "numpy_type": "int64", "metadata": None},
                          {"name": None, "field_name": "__index_level_0__", "pandas_type": "unicode",
                           "numpy_type": "object", "metadata": None}]}
    table = pa.table({"task_index": pa.array([0], pa.int64()), "__index_level_0__": pa.array([text])})
    return table.replace_schema_metadata({"pandas": json.dumps(pandas)})


def export_lerobot_dataset(dataset: EpisodeDataset, out: str | Path) -> Path:
    """Write ``dataset`` as a LeRobot v3.0 dataset in the new folder ``out``.

    Assembled in a temporary folder beside ``out`` and renamed into place.

    Raises:
        DatasetError: ``out`` exists already, or a source file cannot be read.
    """
    target = Path(out)
    with new_folder(target, DatasetError) as staging:
        _write(dataset, staging)
    return target


def _write(dataset: EpisodeDataset, root: Path) -> None:
    fps = dataset.fps
    tables: list[pa.Table] = []
    episodes: dict[str, list[Any]] = {name: [] for name in (
        "episode_index", "tasks", "length", "data/chunk_index", "data/file_index", "dataset_from_index",
        "dataset_to_index", f"{_VIDEO}/chunk_index", f"{_VIDEO}/file_index", f"{_VIDEO}/from_timestamp",
        f"{_VIDEO}/to_timestamp", "meta/episodes/chunk_index", "meta/episodes/file_index", "seed",
        "object_pose", "success")}
    first = 0
    for meta in dataset.episodes:
        arrays = dataset.arrays(meta.index)
        frame_index = np.arange(meta.length, dtype=np.int64)
        tables.append(pa.table({
            **{key: _float32_vectors(getattr(arrays, field)) for key, field in _ARRAYS.items()},
            fmt.REWARD: pa.array(arrays.reward.astype(np.float32)),
            fmt.SUCCESS: pa.array(arrays.success.astype(bool)),
            "timestamp": pa.array((frame_index / fps).astype(np.float32)),
            "frame_index": pa.array(frame_index),
            "episode_index": pa.array(np.full(meta.length, meta.index, dtype=np.int64)),
            "index": pa.array(frame_index + first),
            "task_index": pa.array(np.zeros(meta.length, dtype=np.int64)),
        }))
        row = {"episode_index": meta.index, "tasks": [TASK_TEXTS[dataset.task]], "length": meta.length, "data/chunk_index": 0,
               "data/file_index": 0, "dataset_from_index": first, "dataset_to_index": first + meta.length,
               f"{_VIDEO}/chunk_index": 0, f"{_VIDEO}/file_index": 0, f"{_VIDEO}/from_timestamp": first / fps,
               f"{_VIDEO}/to_timestamp": (first + meta.length) / fps, "meta/episodes/chunk_index": 0,
               "meta/episodes/file_index": 0, "seed": meta.seed,
               "object_pose": [float(v) for v in meta.object_pose], "success": meta.success}
        for name, value in row.items():
            episodes[name].append(value)
        first += meta.length
    for relative, table in ((Path(DATA_PATH.format(chunk_index=0, file_index=0)), pa.concat_tables(tables)),
                            (EPISODES_DIR / f"{FILE}.parquet", pa.table(episodes)), (TASKS_PATH, _tasks_table(TASK_TEXTS[dataset.task]))):
        (root / relative).parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(table, root / relative)
    video = root / VIDEO_PATH.format(video_key=fmt.IMAGE_TOP, chunk_index=0, file_index=0)
    video.parent.mkdir(parents=True)
    concatenate_videos([dataset.root / fmt.video_path(e.index) for e in dataset.episodes], video)
    stats = {key: {name: np.asarray(value).tolist() for name, value in values.items()}
             for key, values in dataset.stats.items()}
    (root / fmt.STATS_PATH).write_text(json.dumps(stats, indent=1))
    info = {
        "codebase_version": CODEBASE_VERSION, "robot_type": dataset.info.get("robot_type", "aloha"),
        "total_episodes": len(dataset), "total_frames": first, "total_tasks": 1, "chunks_size": fmt.CHUNK_SIZE,
        "data_files_size_in_mb": 100, "video_files_size_in_mb": 200, "fps": fps,
        "splits": {"train": f"0:{len(dataset)}"}, "data_path": DATA_PATH, "video_path": VIDEO_PATH,
        "features": _features(dataset.image_size, fps),
    }
    (root / fmt.INFO_PATH).write_text(json.dumps(info, indent=4))


class LeRobotV3Dataset(EpisodeDataset):
    """A LeRobot v3.0 dataset folder read as an :class:`EpisodeDataset` (use :meth:`open_v3`)."""

    _rows: Any  # the whole data table (pyarrow), rows by global frame index

    @classmethod
    def open_v3(cls, root: Path, info: dict[str, Any]) -> LeRobotV3Dataset:
        features = info.get("features", {})
        missing = [key for key in (fmt.STATE, fmt.ACTION, fmt.IMAGE_TOP) if key not in features]
        if missing or features[fmt.IMAGE_TOP].get("dtype") != "video":
            raise DatasetError(f"{root / fmt.INFO_PATH}: acorn trains on {fmt.STATE}, {fmt.ACTION} and the "
                               f"{fmt.IMAGE_TOP} video; this dataset lacks {missing or [fmt.IMAGE_TOP + ' video']}")
        files = sorted((root / EPISODES_DIR).glob("*/*.parquet"))
        if not files:
            raise DatasetError(f"{root / EPISODES_DIR} holds no episodes parquet file")
        try:
            table = pa.concat_tables([pq.read_table(f) for f in files]).to_pylist()
        except (pa.ArrowException, OSError) as error:
            raise DatasetError(f"{root / EPISODES_DIR} is corrupt: {error}") from error
        episodes = [EpisodeMeta(index=int(row["episode_index"]), seed=int(row.get("seed", row["episode_index"])),
                                object_pose=np.asarray(row.get("object_pose") or row.get("cube_pose") or [np.nan] * 7, dtype=np.float64),
                                success=bool(row.get("success", False)), length=int(row["length"]))
                    for row in table]
        if [e.index for e in episodes] != list(range(len(episodes))) or not episodes:
            raise DatasetError(f"{root / EPISODES_DIR}: episode indices must run 0..N-1 (N >= 1)")
        raw = read_json(root / fmt.STATS_PATH)
        try:
            stats = {key: {name: np.asarray(raw[key][name], dtype=np.float32) for name in ("mean", "std", "min", "max")}
                     for key in (fmt.STATE, fmt.ACTION, fmt.IMAGE_TOP)}
        except (KeyError, TypeError, ValueError) as error:
            raise DatasetError(f"{root / fmt.STATS_PATH} lacks a statistic: {error}") from error
        dataset = cls(root, info, episodes, stats)
        dataset._rows = table
        return dataset

    def _row(self, index: int) -> dict[str, Any]:
        self._check_index(index)
        row: dict[str, Any] = self._rows[index]
        return row

    def arrays(self, index: int) -> EpisodeArrays:
        if index in self._arrays:
            return self._arrays[index]
        row = self._row(index)
        path = self.root / self.info["data_path"].format(chunk_index=row["data/chunk_index"],
                                                         file_index=row["data/file_index"])
        try:
            table = pq.read_table(path, filters=[("episode_index", "=", index)])
        except (pa.ArrowException, OSError) as error:
            raise DatasetError(f"dataset file {path} is unreadable: {error}") from error
        length = self.episodes[index].length
        if table.num_rows != length:
            raise DatasetError(f"{path} has {table.num_rows} rows of episode {index}, meta/episodes says {length}")
        table = table.sort_by("frame_index")

        def vectors(key: str, size: int) -> np.ndarray:
            if key not in table.column_names:
                return np.full((length, size), np.nan)
            column = table.column(key).combine_chunks()
            return np.asarray(column.to_pylist(), dtype=np.float64).reshape(length, size)

        def scalars(key: str, dtype: type) -> np.ndarray:
            if key not in table.column_names:
                return np.zeros(length, dtype) if dtype is bool else np.full(length, np.nan, dtype)
            return np.asarray(table.column(key).to_numpy(), dtype=dtype)

        arrays = EpisodeArrays(**{field: vectors(key, fmt.VECTOR_FEATURES[key]) for key, field in _ARRAYS.items()},
                               reward=scalars(fmt.REWARD, np.float32), success=scalars(fmt.SUCCESS, bool))
        self._arrays[index] = arrays
        return arrays

    def frames(self, index: int) -> np.ndarray:
        row = self._row(index)
        path = self.root / self.info["video_path"].format(video_key=fmt.IMAGE_TOP,
                                                          chunk_index=row[f"{_VIDEO}/chunk_index"],
                                                          file_index=row[f"{_VIDEO}/file_index"])
        start = round(float(row[f"{_VIDEO}/from_timestamp"]) * self.fps)
        return read_frame_range(path, start=start, count=self.episodes[index].length, fps=self.fps)
