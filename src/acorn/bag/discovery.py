"""Expand the paths a user gives (bags, or folders holding bags at any depth) into bags."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from acorn.bag.metadata import METADATA_FILE
from acorn.errors import BagError


def is_bag(path: Path) -> bool:
    """A single ``.mcap`` file, or a folder with ``metadata.yaml`` or ``.mcap`` files in it."""
    if path.is_file():
        return path.suffix == ".mcap"
    return path.is_dir() and ((path / METADATA_FILE).is_file() or any(path.glob("*.mcap")))


def find_bags(paths: Iterable[Path | str]) -> list[Path]:
    """The bags the ``paths`` name, in order: a bag as it is, a folder as the bags below it.

    A folder that is a bag is not searched further (its MCAP files are its own); below other
    folders the bags are found at any depth (``OUT/bags/<policy>/<noise>/<episode>`` as
    ``acorn eval`` writes them), sorted by path.

    Raises:
        BagError: a path does not exist, or a folder holds no bag at any depth.
    """
    found: list[Path] = []
    for given in map(Path, paths):
        if not given.exists():
            raise BagError(f"{given} does not exist; pass a bag folder, an .mcap file or a folder holding bags")
        if is_bag(given) or given.is_file():
            found.append(given)  # a file that is not .mcap: the reader says what is wrong with it
            continue
        below = sorted(_bags_below(given))
        if not below:
            raise BagError(f"{given} holds no rosbag2 bag at any depth (no {METADATA_FILE} or .mcap file)")
        found.extend(below)
    return found


def _bags_below(folder: Path) -> Iterable[Path]:
    # folder is no bag, so it holds no .mcap file itself: only its sub-folders can be bags
    for child in folder.iterdir():
        if child.is_dir():
            yield from ([child] if is_bag(child) else _bags_below(child))
