"""rosbag2 MCAP bags without ROS: writing, reading, episode records for scoring.

- :class:`BagWriter`: one bag directory (metadata.yaml + one MCAP file) from raw CDR messages.
- :class:`BagReader`: our bags, plain rosbag2 directories and single ``.mcap`` files, including
  bags that were never closed (kill -9).
- :func:`read_episode_records`: the :class:`~acorn.safety.records.EpisodeRecord` of each episode
  in some bags (imported on first use: it pulls in :mod:`acorn.safety`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from acorn.bag.reader import BagMessage, BagReader, TopicInfo
from acorn.bag.writer import BagWriter

if TYPE_CHECKING:
    from acorn.bag.episodes import read_episode_records

__all__ = ["BagMessage", "BagReader", "BagWriter", "TopicInfo", "read_episode_records"]


def __getattr__(name: str) -> Any:
    if name == "read_episode_records":
        from acorn.bag.episodes import read_episode_records

        return read_episode_records
    raise AttributeError(f"module 'acorn.bag' has no attribute {name!r}")
