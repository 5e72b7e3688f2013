"""Write an acorn dataset (layout in :mod:`acorn.data.format`).

Two steps, so that collection workers can encode video in parallel:

1. :class:`EpisodeRecorder` takes one episode step by step, streams the camera frames into an MP4
   file and keeps the (small) numeric arrays; ``finish()`` gives a :class:`RecordedEpisode`.
2. :class:`DatasetWriter` (a context manager) gives each recorded episode its index, moves its
   video into place, writes its parquet file, and on close writes ``meta/`` (stats, episodes,
   info with the manifest). ``meta/info.json`` is written last: a folder without it is an
   interrupted write, which :meth:`EpisodeDataset.open` refuses.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import sys
import uuid
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from acorn.data import format as fmt
from acorn.data.video import VideoWriter
from acorn.errors import ConfigError, DatasetError

STAGING_DIR = ".staging"
# Image statistics are taken over every frame on a 4 x 4 pixel grid (1/16 of the pixels), through
# per-channel histograms: exact for those pixels, and cheap next to rendering and encoding.
IMAGE_STATS_STRIDE = 4


@dataclass
class _RunningStats:
    """Per-dimension count, sum, sum of squares, min and max in float64."""

    dim: int
    count: int = 0
    total: np.ndarray = field(init=False)
    squares: np.ndarray = field(init=False)
    low: np.ndarray = field(init=False)
    high: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.total = np.zeros(self.dim)
        self.squares = np.zeros(self.dim)
        self.low = np.full(self.dim, np.inf)
        self.high = np.full(self.dim, -np.inf)

    def add(self, values: np.ndarray) -> None:
        rows = np.asarray(values, dtype=np.float64).reshape(-1, self.dim)  # (n, dim)
        self.count += rows.shape[0]
        self.total += rows.sum(axis=0)
        self.squares += np.square(rows).sum(axis=0)
        self.low = np.minimum(self.low, rows.min(axis=0))
        self.high = np.maximum(self.high, rows.max(axis=0))

    def merge(self, other: _RunningStats) -> None:
        self.count += other.count
        self.total += other.total
        self.squares += other.squares
        self.low = np.minimum(self.low, other.low)
        self.high = np.maximum(self.high, other.high)

    def summary(self) -> dict[str, list[float]]:
        if self.count == 0:
            raise DatasetError("no data to compute statistics from")
        mean = self.total / self.count
        std = np.sqrt(np.maximum(self.squares / self.count - np.square(mean), 0.0))
        return {"mean": mean.tolist(), "std": std.tolist(), "min": self.low.tolist(),
                "max": self.high.tolist(), "count": [float(self.count)]}


@dataclass
class RecordedEpisode:
    """One finished episode: numeric arrays, its video file and its image statistics.

    Shapes (``T`` control steps): ``qpos``/``qvel``/``action`` ``(T, 14)``, ``ee_positions``
    ``(T, 6)`` (left xyz, right xyz [m]), ``reward`` ``(T,)``, ``success_steps`` ``(T,)`` bool.
    """

    seed: int
    object_pose: np.ndarray  # (7 per object,) xyz [m] + wxyz quaternion of each at reset
    qpos: np.ndarray
    qvel: np.ndarray
    action: np.ndarray
    ee_positions: np.ndarray
    reward: np.ndarray
    success_steps: np.ndarray
    video_file: Path
    image_size: tuple[int, int]
    image_stats: _RunningStats

    @property
    def length(self) -> int:
        return int(self.action.shape[0])

    @property
    def success(self) -> bool:
        return bool(self.success_steps.any())


class EpisodeRecorder:
    """Record one episode step by step; frames go straight into ``video_file``.

    ``add(qpos, qvel, ee_positions, image, action, reward, success)`` once per control step with
    the observation *before* the command and what stepping with it returned.
    """

    def __init__(self, video_file: Path, *, seed: int, object_pose: np.ndarray,
                 image_size: tuple[int, int], fps: int) -> None:
        self.seed = int(seed)
        self.object_pose = np.asarray(object_pose, dtype=np.float64).reshape(-1)
        if self.object_pose.size == 0 or self.object_pose.size % 7:
            raise ConfigError(f"object_pose must hold 7 values per object, got {self.object_pose.size}")
        self.image_size = (int(image_size[0]), int(image_size[1]))
        self.video_file = video_file
        self._video = VideoWriter(video_file, height=self.image_size[0], width=self.image_size[1],
                                  fps=fps)
        self._rows: dict[str, list[Any]] = {k: [] for k in
                                                   ("qpos", "qvel", "ee", "action", "reward", "success")}
        self._histogram = np.zeros((3, 256), dtype=np.int64)  # pixel counts per channel value

    def add(self, *, qpos: np.ndarray, qvel: np.ndarray, ee_positions: np.ndarray,
            image: np.ndarray, action: np.ndarray, reward: float, success: bool) -> None:
        for name, value, size in (("qpos", qpos, 14), ("qvel", qvel, 14), ("ee", ee_positions, 6),
                                  ("action", action, 14)):
            array = np.asarray(value, dtype=np.float64).reshape(-1)
            if array.shape != (size,):
                raise DatasetError(f"{name} must have {size} values per step, got shape {np.shape(value)}")
            self._rows[name].append(array)
        self._rows["reward"].append(np.float64(reward))
        self._rows["success"].append(np.bool_(success))
        self._video.write(image)
        grid = image[::IMAGE_STATS_STRIDE, ::IMAGE_STATS_STRIDE].reshape(-1, 3)  # (n, 3) uint8
        for channel in range(3):  # a 256-bin histogram per channel: exact and ~20x cheaper
            self._histogram[channel] += np.bincount(grid[:, channel], minlength=256)

    def finish(self) -> RecordedEpisode:
        """Close the video and return the episode."""
        self._video.close()
        if not self._rows["action"]:
            raise DatasetError(f"episode seed {self.seed} has no steps")
        rows = {k: np.stack(v) for k, v in self._rows.items()}
        levels = np.arange(256) / 255.0  # pixel value in [0, 1] of each histogram bin
        image_stats = _RunningStats(3)
        image_stats.count = int(self._histogram[0].sum())
        image_stats.total = (self._histogram * levels).sum(axis=1)
        image_stats.squares = (self._histogram * np.square(levels)).sum(axis=1)
        seen = self._histogram > 0  # (3, 256)
        image_stats.low = np.array([levels[np.argmax(row)] for row in seen])
        image_stats.high = np.array([levels[255 - np.argmax(row[::-1])] for row in seen])
        return RecordedEpisode(
            seed=self.seed, object_pose=self.object_pose, qpos=rows["qpos"], qvel=rows["qvel"],
            action=rows["action"], ee_positions=rows["ee"], reward=rows["reward"],
            success_steps=rows["success"], video_file=self.video_file,
            image_size=self.image_size, image_stats=image_stats,
        )

    def abort(self) -> None:
        """Drop the episode (a failed replay): close and delete its video."""
        try:
            self._video.close()
        finally:
            self.video_file.unlink(missing_ok=True)


def _vector_column(values: np.ndarray) -> pa.FixedSizeListArray:
    rows = np.ascontiguousarray(values, dtype=np.float64)  # (T, D)
    return pa.FixedSizeListArray.from_arrays(pa.array(rows.reshape(-1)), rows.shape[1])


def package_versions() -> dict[str, str]:
    """Versions recorded in every manifest."""
    import mujoco  # noqa: PLC0415 - only needed for the manifest

    import acorn

    return {"acorn": acorn.__version__, "mujoco": mujoco.__version__, "numpy": np.__version__,
            "pyarrow": pa.__version__, "python": platform.python_version()}


def check_target(root: Path, *, overwrite: bool) -> bool:
    """Whether writing a dataset at ``root`` replaces an existing one (True) or not (False).

    Raises:
        DatasetError: ``root`` is a file, a non-empty folder without ``overwrite``, or a
            non-empty folder that holds no acorn dataset (never deleted, even with ``overwrite``).
    """
    if not root.exists():
        return False
    if not root.is_dir():
        raise DatasetError(f"{root} exists and is not a folder, not writing a dataset there")
    if not any(root.iterdir()):
        return False
    if not overwrite:
        raise DatasetError(f"{root} exists already, not overwriting (pass --overwrite)")
    if not (root / fmt.INFO_PATH).is_file() and not (root / STAGING_DIR).is_dir():
        raise DatasetError(f"{root} is not empty and holds no acorn dataset; refusing to delete it "
                           "even with --overwrite (choose another --out)")
    return True


class DatasetWriter:
    """Create a dataset folder and add episodes to it; a context manager.

    Args:
        root: the dataset folder. It must not exist, or be empty, unless ``overwrite``; with
            ``overwrite`` an existing *dataset* (a folder with ``meta/info.json``) is replaced,
            anything else is refused so a typo cannot delete an unrelated folder.
        fps: control rate [Hz].
        image_size: stored camera frame size ``(height, width)``.
        command: the generating command line, stored in the manifest.
        extra: more manifest entries (e.g. expert settings).
    """

    def __init__(self, root: Path, *, fps: int, image_size: tuple[int, int],
                 command: str | None = None, overwrite: bool = False,
                 extra: dict[str, Any] | None = None) -> None:
        root = Path(root)
        if check_target(root, overwrite=overwrite):
            shutil.rmtree(root)
        self.root = root
        self.fps = int(fps)
        self.image_size = (int(image_size[0]), int(image_size[1]))
        self.command = command if command is not None else " ".join(sys.argv)
        self.extra = dict(extra or {})
        (root / STAGING_DIR).mkdir(parents=True, exist_ok=True)
        self._episodes: list[dict[str, Any]] = []
        self._failed: list[dict[str, Any]] = []
        self._stats = {key: _RunningStats(size) for key, size in fmt.VECTOR_FEATURES.items()}
        self._stats[fmt.REWARD] = _RunningStats(1)
        self._image_stats = _RunningStats(3)
        self._frames = 0
        self._closed = False
        self._started = datetime.now(UTC)

    @property
    def episode_count(self) -> int:
        """Episodes added so far."""
        return len(self._episodes)

    @property
    def frame_count(self) -> int:
        """Control steps added so far."""
        return self._frames

    # -- recording ---------------------------------------------------------------------------
    def recorder(self, *, seed: int, object_pose: np.ndarray) -> EpisodeRecorder:
        """A recorder whose video goes to this dataset's staging folder."""
        video = self.root / STAGING_DIR / f"seed_{seed}_{uuid.uuid4().hex[:8]}.mp4"
        return EpisodeRecorder(video, seed=seed, object_pose=object_pose, image_size=self.image_size,
                               fps=self.fps)

    def staging_dir(self) -> Path:
        """Where workers may put videos of episodes not yet added."""
        return self.root / STAGING_DIR

    def add(self, episode: RecordedEpisode) -> int:
        """Add a recorded episode; returns its episode index."""
        if self._closed:
            raise DatasetError("dataset writer is closed")
        if episode.image_size != self.image_size:
            raise DatasetError(f"episode frames are {episode.image_size}, dataset is {self.image_size}")
        index = len(self._episodes)
        length = episode.length
        target_video = self.root / fmt.video_path(index)
        target_video.parent.mkdir(parents=True, exist_ok=True)
        os.replace(episode.video_file, target_video)
        frame_index = np.arange(length, dtype=np.int64)
        table = pa.table({
            fmt.STATE: _vector_column(episode.qpos),
            fmt.VELOCITY: _vector_column(episode.qvel),
            fmt.EE_POSITIONS: _vector_column(episode.ee_positions),
            fmt.ACTION: _vector_column(episode.action),
            fmt.REWARD: pa.array(episode.reward.astype(np.float32)),
            fmt.SUCCESS: pa.array(episode.success_steps.astype(bool)),
            "episode_index": pa.array(np.full(length, index, dtype=np.int64)),
            "frame_index": pa.array(frame_index),
            "index": pa.array(frame_index + self._frames),
            "timestamp": pa.array((frame_index / self.fps).astype(np.float32)),
        })
        target_data = self.root / fmt.data_path(index)
        target_data.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(table, target_data, compression="zstd")
        for key, values in ((fmt.STATE, episode.qpos), (fmt.VELOCITY, episode.qvel),
                            (fmt.EE_POSITIONS, episode.ee_positions), (fmt.ACTION, episode.action),
                            (fmt.REWARD, episode.reward)):
            self._stats[key].add(np.asarray(values, dtype=np.float64))
        self._image_stats.merge(episode.image_stats)
        self._frames += length
        self._episodes.append({
            "episode_index": index, "seed": episode.seed,
            "object_pose": [float(v) for v in episode.object_pose], "success": episode.success,
            "length": length,
        })
        return index

    def note_failed(self, seed: int, reason: str) -> None:
        """Count an episode that was not written (e.g. a failed expert replay)."""
        self._failed.append({"seed": int(seed), "reason": reason})

    # -- closing -----------------------------------------------------------------------------
    def close(self) -> None:
        """Write ``meta/`` and remove the staging folder."""
        if self._closed:
            return
        if not self._episodes:
            raise DatasetError(f"no episode was added to {self.root}; nothing to write")
        meta = self.root / "meta"
        meta.mkdir(parents=True, exist_ok=True)
        with (self.root / fmt.EPISODES_PATH).open("w") as stream:
            for entry in self._episodes:
                stream.write(json.dumps(entry) + "\n")
        stats: dict[str, dict[str, Any]] = {key: value.summary() for key, value in self._stats.items()}
        image = self._image_stats.summary()
        # image stats as (3, 1, 1), LeRobot's layout for per-channel image statistics
        stats[fmt.IMAGE_TOP] = {k: [[[v]] for v in vals] for k, vals in image.items()
                                if k != "count"}
        stats[fmt.IMAGE_TOP]["count"] = image["count"]
        (self.root / fmt.STATS_PATH).write_text(json.dumps(stats, indent=1))
        height, width = self.image_size
        info = {
            "acorn_format": fmt.FORMAT_NAME,
            "format_version": fmt.FORMAT_VERSION,
            "robot_type": "aloha",
            "task": "transfer_cube",
            "fps": self.fps,
            "total_episodes": len(self._episodes),
            "total_frames": self._frames,
            "chunks_size": fmt.CHUNK_SIZE,
            "data_path": fmt.DATA_PATH_TEMPLATE,
            "video_path": fmt.VIDEO_PATH_TEMPLATE,
            "features": {
                **{key: {"dtype": "float64", "shape": [size]} for key, size in fmt.VECTOR_FEATURES.items()},
                fmt.REWARD: {"dtype": "float32", "shape": [1]},
                fmt.SUCCESS: {"dtype": "bool", "shape": [1]},
                fmt.IMAGE_TOP: {"dtype": "video", "shape": [height, width, 3],
                                "names": ["height", "width", "channel"],
                                "video_info": {"codec": "h264", "pix_fmt": "yuv420p", "fps": self.fps}},
            },
            "manifest": {
                "command": self.command,
                "created": self._started.isoformat(timespec="seconds"),
                "versions": package_versions(),
                "attempted_episodes": len(self._episodes) + len(self._failed),
                "failed_episodes": self._failed,
                **self.extra,
            },
        }
        shutil.rmtree(self.root / STAGING_DIR, ignore_errors=True)
        tmp = self.root / "meta" / "info.json.tmp"
        tmp.write_text(json.dumps(info, indent=1))
        os.replace(tmp, self.root / fmt.INFO_PATH)
        self._closed = True

    def __enter__(self) -> DatasetWriter:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if exc_type is None:
            self.close()
        # on error, leave the folder without meta/info.json: it reads as an interrupted write
