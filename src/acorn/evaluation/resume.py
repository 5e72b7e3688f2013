"""Which episodes of a sweep are done: the bags on disk are the truth, read with the bag reader.

An episode is done when its condition's folder holds a bag for its seed that
:func:`acorn.bag.read_episode_records` reads as exactly one *complete* record (bag closed, end
event present, every step whole) of that seed. Everything else found for a planned seed — a
bag a killed run left half-written, an unreadable file, a second bag of a finished seed — is
moved aside (``aside/<time>/<policy>/<noise>/``), never scored and never deleted, and the
episode is run again.
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from acorn.bag.episodes import answers_terminal_observation, read_finished  # noqa: F401 - part of this module's API
from acorn.evaluation.plan import bag_folder, bag_pattern
from acorn.safety.records import EpisodeRecord


@dataclass
class Moved:
    """A bag moved out of the way, and why."""

    source: Path
    target: Path
    reason: str


@dataclass
class ConditionState:
    """What one (policy, noise) folder holds for the planned seeds."""

    done: dict[int, EpisodeRecord] = field(default_factory=dict)
    moved: list[Moved] = field(default_factory=list)

    def pending(self, seeds: Sequence[int]) -> list[int]:
        """The planned seeds without a finished episode."""
        return [seed for seed in seeds if seed not in self.done]


def move_aside(bag: Path, out: Path, *, label: str, noise: str, reason: str, stamp: str | None = None) -> Moved:
    """Move ``bag`` to ``out/aside/<stamp>/<label>/<noise>/`` (a new name if taken)."""
    stamp = stamp or time.strftime("%Y%m%dT%H%M%S")
    folder = Path(out) / "aside" / stamp / label / noise
    folder.mkdir(parents=True, exist_ok=True)
    target = folder / bag.name
    counter = 1
    while target.exists():
        target = folder / f"{bag.name}.{counter}"
        counter += 1
    shutil.move(str(bag), str(target))
    (folder / f"{target.name}.why.txt").write_text(reason + "\n")
    return Moved(bag, target, reason)


def scan_condition(
    out: Path, label: str, noise: str, seeds: Sequence[int], *, known: dict[int, EpisodeRecord] | None = None
) -> ConditionState:
    """Read the bags of the planned ``seeds`` of one condition; move the unusable ones aside.

    ``known``: records already read (by seed) whose bag is still in place; not read again.
    """
    folder = bag_folder(out, label, noise)
    state = ConditionState()
    stamp = time.strftime("%Y%m%dT%H%M%S")
    for seed in seeds:
        bags = sorted(folder.glob(bag_pattern(seed))) if folder.is_dir() else []
        for bag in bags:
            if seed in state.done:
                kept = state.done[seed].info["bag"]
                state.moved.append(move_aside(bag, out, label=label, noise=noise, stamp=stamp,
                                              reason=f"a second bag of seed {seed}; kept {kept}"))
                continue
            previous = (known or {}).get(seed)
            if previous is not None and Path(previous.info.get("bag", "")).resolve() == bag.resolve():
                state.done[seed] = previous
                continue
            record, why = read_finished(bag, label=label, noise=noise, seed=seed)
            if record is None:
                state.moved.append(move_aside(bag, out, label=label, noise=noise, stamp=stamp, reason=why))
            else:
                state.done[seed] = record
    return state
