"""The on-disk layout of an acorn dataset (format version 1), named once.

The layout follows LeRobot's v2 datasets so a LeRobot user finds their way around::

    DIR/
      meta/info.json          format version, fps, features, counts, path templates, and the
                              manifest: generating command, package/mujoco/numpy versions,
                              attempted and failed seeds, the task
      meta/episodes.jsonl     one JSON object per episode: episode_index, seed, object_pose
                              (7 per object; datasets before the insertion task: cube_pose),
                              success, length
      meta/stats.json         mean/std/min/max per feature (image stats per channel in [0, 1])
      data/chunk-000/episode_000000.parquet    one row per control step (columns below)
      videos/chunk-000/observation.images.top/episode_000000.mp4   H.264, one frame per row

Vectors are stored as float64 (LeRobot uses float32): the joint sim is chaotic in contact, so
float32-rounded commands replay to a visibly different grasp after ~200 steps, while float64
replays bit-identically (tested). Training samples are float32.

It is *not* claimed to load in LeRobot's own ``LeRobotDataset`` (the info schema differs in
details: ``acorn_format`` instead of ``codebase_version``, extra columns); the column names and
the folder scheme are LeRobot's.

Row ``t`` of an episode holds the observation *before* command ``t`` (``observation.*``), the
command ``action`` sent at ``t``, and what stepping with it gave (``next.reward``,
``next.success``). An episode of length ``T`` therefore holds ``T`` commands; the state after the
last one is not stored (as in LeRobot).
"""

from __future__ import annotations

from pathlib import Path
from typing import Final, Literal

#: The only format this code reads and writes.
FORMAT_NAME: Final = "acorn-dataset"
FORMAT_VERSION: Final[Literal[1]] = 1
CHUNK_SIZE: Final = 1000  # episodes per chunk folder, as in LeRobot

INFO_PATH: Final = Path("meta/info.json")
EPISODES_PATH: Final = Path("meta/episodes.jsonl")
STATS_PATH: Final = Path("meta/stats.json")
DATA_PATH_TEMPLATE: Final = "data/chunk-{chunk:03d}/episode_{index:06d}.parquet"
VIDEO_PATH_TEMPLATE: Final = "videos/chunk-{chunk:03d}/{key}/episode_{index:06d}.mp4"

# Column names (LeRobot's where LeRobot has one).
STATE: Final = "observation.state"  # (14,) qpos in gym-aloha order [rad], grippers normalised
VELOCITY: Final = "observation.velocity"  # (14,) qvel [rad/s], grippers normalised per second
EE_POSITIONS: Final = "observation.ee_positions"  # (6,) left xyz, right xyz, world frame [m]
ACTION: Final = "action"  # (14,) joint-position command
REWARD: Final = "next.reward"  # contact stage 0-4 after the command
SUCCESS: Final = "next.success"  # bool, task solved after the command
IMAGE_TOP: Final = "observation.images.top"  # video feature, (H, W, 3) uint8 RGB
INDEX_COLUMNS: Final = ("episode_index", "frame_index", "index", "timestamp")
VECTOR_FEATURES: Final[dict[str, int]] = {STATE: 14, VELOCITY: 14, EE_POSITIONS: 6, ACTION: 14}


def data_path(index: int) -> Path:
    return Path(DATA_PATH_TEMPLATE.format(chunk=index // CHUNK_SIZE, index=index))


def video_path(index: int, key: str = IMAGE_TOP) -> Path:
    return Path(VIDEO_PATH_TEMPLATE.format(chunk=index // CHUNK_SIZE, key=key, index=index))
