"""Constants of the bag tests (imported as ``bag_support``; ``conftest`` names clash across folders)."""

from __future__ import annotations

import os
from pathlib import Path

#: Real rosbag2 / MCAP files written by other projects' tools (see its README.md).
REALBAGS = Path(
    os.environ.get("ACORN_REALBAGS", Path(__file__).resolve().parents[3] / "shared" / "fixtures" / "realbags")
)

#: The custom metadata the episode fixture's bag carries.
METADATA = {"policy": "act_acorn", "noise": "normal", "seed": "7", "acorn_version": "0.1.0"}
