"""Read an acorn dataset (layout in :mod:`acorn.data.format`).

:class:`EpisodeDataset` gives metadata, statistics and per-episode arrays and frames without
torch; :class:`ChunkSampleDataset` (torch, in :mod:`acorn.data.samples`, importable from here)
yields training samples.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from acorn.data import format as fmt
from acorn.data.video import read_frames
from acorn.errors import DatasetError
from acorn.task import DEFAULT_TASK


@dataclass(frozen=True)
class EpisodeMeta:
    """One episode's entry in ``meta/episodes.jsonl``."""

    index: int
    seed: int
    object_pose: np.ndarray  # (7 per object,) xyz [m] + wxyz quaternion of each at reset
    success: bool
    length: int  # control steps


@dataclass(frozen=True)
class EpisodeArrays:
    """The numeric columns of one episode (float64 as stored; ``T`` control steps)."""

    qpos: np.ndarray  # (T, 14) observation.state
    qvel: np.ndarray  # (T, 14) observation.velocity
    action: np.ndarray  # (T, 14)
    ee_positions: np.ndarray  # (T, 6) left xyz, right xyz [m]
    reward: np.ndarray  # (T,) next.reward
    success: np.ndarray  # (T,) next.success


def read_json(path: Path) -> Any:
    if not path.is_file():
        raise DatasetError(f"dataset file {path} is missing (not an acorn dataset, or its write "
                           "was interrupted: collect it again with --overwrite)")
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise DatasetError(f"dataset file {path} is corrupt: {error}") from error


def _vector(table: pa.Table, name: str, size: int, path: Path) -> np.ndarray:
    column = table.column(name).combine_chunks()
    if not pa.types.is_fixed_size_list(column.type) or column.type.list_size != size:
        raise DatasetError(f"{path}: column {name!r} is {column.type}, expected {size} floats per row")
    return np.asarray(column.flatten().to_numpy(zero_copy_only=False), dtype=np.float64).reshape(-1, size)


class EpisodeDataset:
    """An opened dataset folder. Use :meth:`open`."""

    def __init__(self, root: Path, info: dict[str, Any], episodes: list[EpisodeMeta],
                 stats: dict[str, dict[str, np.ndarray]]) -> None:
        self.root = root
        self.info = info
        self.episodes = episodes
        self.stats = stats
        self._arrays: dict[int, EpisodeArrays] = {}

    @classmethod
    def open(cls, path: str | Path) -> EpisodeDataset:
        """Open and validate a dataset folder: ours, or LeRobot's format v3.0
        (:class:`acorn.data.lerobot_v3.LeRobotV3Dataset`).

        Raises:
            DatasetError: missing folder or file, corrupt metadata, or an unknown format version
                (the message names the file).
        """
        root = Path(path)
        if not root.is_dir():
            raise DatasetError(f"dataset folder {root} does not exist (create it with acorn collect)")
        info_path = root / fmt.INFO_PATH
        info = read_json(info_path)
        from acorn.data.lerobot_v3 import CODEBASE_VERSION, LeRobotV3Dataset, is_lerobot_v3

        if is_lerobot_v3(info):
            return LeRobotV3Dataset.open_v3(root, info)
        if not isinstance(info, dict) or info.get("acorn_format") != fmt.FORMAT_NAME:
            raise DatasetError(f"{info_path} describes neither an {fmt.FORMAT_NAME} nor a LeRobot dataset of "
                               f"codebase_version {CODEBASE_VERSION!r} (got {info.get('codebase_version')!r})"
                               if isinstance(info, dict) else f"{info_path} does not describe a dataset")
        if info.get("format_version") != fmt.FORMAT_VERSION:
            raise DatasetError(f"{info_path}: unknown format version {info.get('format_version')!r}; "
                               f"this acorn reads version {fmt.FORMAT_VERSION}")
        episodes_path = root / fmt.EPISODES_PATH
        if not episodes_path.is_file():
            raise DatasetError(f"dataset file {episodes_path} is missing")
        episodes: list[EpisodeMeta] = []
        for number, line in enumerate(episodes_path.read_text().splitlines(), start=1):
            try:
                entry = json.loads(line)
                episodes.append(EpisodeMeta(
                    index=int(entry["episode_index"]), seed=int(entry["seed"]),
                    object_pose=np.asarray(entry.get("object_pose", entry.get("cube_pose")), dtype=np.float64).reshape(-1),
                    success=bool(entry["success"]), length=int(entry["length"])))
            except (json.JSONDecodeError, KeyError, TypeError, ValueError) as error:
                raise DatasetError(f"{episodes_path} line {number} is corrupt: {error}") from error
        if [e.index for e in episodes] != list(range(len(episodes))) or not episodes:
            raise DatasetError(f"{episodes_path}: episode indices must run 0..N-1 (N >= 1)")
        stats_path = root / fmt.STATS_PATH
        raw_stats = read_json(stats_path)
        try:
            stats = {key: {name: np.asarray(raw_stats[key][name], dtype=np.float32)
                           for name in ("mean", "std", "min", "max")}
                     for key in (fmt.STATE, fmt.VELOCITY, fmt.EE_POSITIONS, fmt.ACTION, fmt.IMAGE_TOP)}
        except (KeyError, TypeError, ValueError) as error:
            raise DatasetError(f"{stats_path} is corrupt: missing or bad entry {error}") from error
        for episode in episodes:
            for relative in (fmt.data_path(episode.index), fmt.video_path(episode.index)):
                if not (root / relative).is_file():
                    raise DatasetError(f"dataset file {root / relative} is missing")
        return cls(root, info, episodes, stats)

    # -- metadata ----------------------------------------------------------------------------
    @property
    def fps(self) -> int:
        return int(self.info["fps"])

    @property
    def image_size(self) -> tuple[int, int]:
        """Stored camera frame size ``(height, width)``."""
        height, width, _ = self.info["features"][fmt.IMAGE_TOP]["shape"]
        return int(height), int(width)

    @property
    def num_frames(self) -> int:
        return sum(e.length for e in self.episodes)

    @property
    def manifest(self) -> dict[str, Any]:
        return dict(self.info.get("manifest", {}))

    @property
    def task(self) -> str:
        """The ALOHA task the demonstrations are of (datasets from before the task was recorded:
        the default, the only task there was)."""
        return str(self.manifest.get("task", DEFAULT_TASK))

    def __len__(self) -> int:
        return len(self.episodes)

    # -- per-episode data --------------------------------------------------------------------
    def _check_index(self, index: int) -> EpisodeMeta:
        if not 0 <= index < len(self.episodes):
            raise DatasetError(f"episode index {index} out of range; the dataset has "
                               f"{len(self.episodes)} episodes (0..{len(self.episodes) - 1})")
        return self.episodes[index]

    def arrays(self, index: int) -> EpisodeArrays:
        """The numeric columns of episode ``index`` (read once, then cached)."""
        meta = self._check_index(index)
        if index in self._arrays:
            return self._arrays[index]
        path = self.root / fmt.data_path(index)
        try:
            table = pq.read_table(path)
        except (pa.ArrowException, OSError) as error:
            raise DatasetError(f"dataset file {path} is corrupt: {error}") from error
        try:
            arrays = EpisodeArrays(
                qpos=_vector(table, fmt.STATE, 14, path),
                qvel=_vector(table, fmt.VELOCITY, 14, path),
                action=_vector(table, fmt.ACTION, 14, path),
                ee_positions=_vector(table, fmt.EE_POSITIONS, 6, path),
                reward=table.column(fmt.REWARD).to_numpy().astype(np.float32),
                success=table.column(fmt.SUCCESS).to_numpy().astype(bool),
            )
        except KeyError as error:
            raise DatasetError(f"dataset file {path} lacks a column: {error}") from error
        if arrays.action.shape[0] != meta.length:
            raise DatasetError(f"dataset file {path} has {arrays.action.shape[0]} rows, "
                               f"{fmt.EPISODES_PATH} says {meta.length}")
        self._arrays[index] = arrays
        return arrays

    def frames(self, index: int) -> np.ndarray:
        """Decoded top-camera frames of episode ``index``: ``(T, H, W, 3)`` uint8 RGB."""
        meta = self._check_index(index)
        frames = read_frames(self.root / fmt.video_path(index), expected=meta.length)
        if frames.shape[1:3] != self.image_size:
            raise DatasetError(f"{self.root / fmt.video_path(index)}: frames are "
                               f"{frames.shape[1:3]}, info says {self.image_size}")
        return frames

    @cached_property
    def all_actions(self) -> np.ndarray:
        """Every action of every episode, ``(N, 14)`` float64."""
        return np.concatenate([self.arrays(e.index).action for e in self.episodes])

    @cached_property
    def all_ee_positions(self) -> np.ndarray:
        """Every end-effector sample of every episode, ``(N, 6)`` float64 [m]."""
        return np.concatenate([self.arrays(e.index).ee_positions for e in self.episodes])


def __getattr__(name: str) -> Any:
    # ChunkSampleDataset needs torch; import it only when asked for.
    if name == "ChunkSampleDataset":
        from acorn.data.samples import ChunkSampleDataset  # noqa: PLC0415

        return ChunkSampleDataset
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
