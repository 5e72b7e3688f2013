"""What a sweep runs: policies x noise levels x seeds, cut into tasks (episode batches).

Every (policy, noise) condition meets the same seeds ``S .. S+N-1``; the noise of step ``k`` of
the episode with seed ``s`` is a function of ``(s, k)`` alone (:func:`acorn.noise.perturb`), so
every policy also meets the same noise draws. A task is one batch of consecutive seeds of one
condition: one worker runs it on one stack (one ROS domain), so a batch must be a run of
consecutive seeds (the sim bridge takes one start seed and increments it at every reset).

On disk (``--out DIR``)::

    sweep.json                      the plan (checked on resume) and the last run's numbers
    episodes.jsonl                  every episode attempt: outcome, wall time, steps
    bags/<policy>/<noise>/          one rosbag2 MCAP bag per finished episode (the truth)
    aside/<time>/<policy>/<noise>/  bags moved out of the way (incomplete, invalid, duplicates)
    logs/<policy>/<noise>/<seeds>/  node logs of each stack
    report/                         Markdown (Table I layout, CIs), JSON, CSV, plots, machine
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

from acorn.errors import ConfigError
from acorn.noise import NOISE_PRESETS

EXPERT: Final = "expert"
#: Episodes per task (one stack bring-up each). Every task starts a fresh worker process and stack:
#: about 4 s of wall time and 6-7 CPU-s on 2 cores. An 80-episode composed sweep on 2 workers
#: (docs/results/overhead/README.md, session 9): batches of 10 gave 212.7 steps/s and 174 CPU-s,
#: batches of 40 269.3 steps/s and 135 CPU-s. Larger batches lose nothing on interruption (a
#: resumed sweep finds the finished episodes by their bags); the cost is a longer tail when the
#: last task runs alone.
DEFAULT_BATCH_SIZE: Final = 50
_LABEL = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")


@dataclass(frozen=True)
class PolicyEntry:
    """One policy of the sweep: a label (report column, folder name) and what to load."""

    label: str
    checkpoint: str  # a checkpoint folder (ours or LeRobot's) or "expert"

    @classmethod
    def parse(cls, text: str) -> PolicyEntry:
        """``LABEL=CHECKPOINT`` (``CHECKPOINT`` a folder or ``expert``); a bare ``expert`` too.

        Raises:
            ConfigError: malformed text, a label outside ``[A-Za-z0-9._-]`` or a missing folder.
        """
        label, sep, checkpoint = text.partition("=")
        if not sep:
            if text.strip() == EXPERT:
                label, checkpoint = EXPERT, EXPERT
            else:
                raise ConfigError(
                    f"--policy {text!r}: write LABEL=CHECKPOINT (e.g. act=checkpoints/act or expert=expert)"
                )
        label, checkpoint = label.strip(), checkpoint.strip()
        if not _LABEL.fullmatch(label):
            raise ConfigError(
                f"--policy {text!r}: label {label!r} must start with a letter or digit and use only "
                "letters, digits, '.', '_' and '-' (it names a folder and a report column)"
            )
        if checkpoint != EXPERT:
            if not checkpoint:
                raise ConfigError(f"--policy {text!r}: no checkpoint after '='")
            if not Path(checkpoint).is_dir():
                raise ConfigError(f"--policy {text!r}: checkpoint folder {checkpoint} does not exist")
            checkpoint = str(Path(checkpoint).resolve())
        return cls(label, checkpoint)


@dataclass(frozen=True)
class Task:
    """One batch: consecutive seeds of one (policy, noise) condition, run on one stack."""

    index: int
    policy: PolicyEntry
    noise: str
    seeds: tuple[int, ...]

    def __post_init__(self) -> None:
        if not self.seeds:
            raise ConfigError("a task needs at least one seed")
        if list(self.seeds) != list(range(self.seeds[0], self.seeds[0] + len(self.seeds))):
            raise ConfigError(f"a task's seeds must be consecutive, got {self.seeds}")

    @property
    def name(self) -> str:
        """``<policy>/<noise>/seeds<first>-<last>``."""
        return f"{self.policy.label}/{self.noise}/seeds{self.seeds[0]}-{self.seeds[-1]}"


def check_plan(policies: Sequence[PolicyEntry], noises: Sequence[str], episodes: int, seed: int) -> None:
    """Refuse duplicate labels or noise levels, unknown presets, no episodes, negative seeds."""
    if not policies:
        raise ConfigError("give at least one --policy LABEL=CHECKPOINT")
    labels = [p.label for p in policies]
    if len(set(labels)) != len(labels):
        raise ConfigError(f"policy labels must be unique, got {labels}")
    if not noises:
        raise ConfigError(f"give at least one --noise level: {', '.join(NOISE_PRESETS)}")
    for noise in noises:
        if noise not in NOISE_PRESETS:
            raise ConfigError(f"unknown noise preset {noise!r}; choose from: {', '.join(NOISE_PRESETS)}")
    if len(set(noises)) != len(noises):
        raise ConfigError(f"noise levels must be unique, got {list(noises)}")
    if episodes < 1:
        raise ConfigError(f"--episodes must be >= 1, got {episodes}")
    if seed < 0:
        raise ConfigError(f"--seed must be >= 0, got {seed}")


def sweep_seeds(episodes: int, seed: int) -> tuple[int, ...]:
    """The seeds every condition meets: ``seed .. seed + episodes - 1``."""
    return tuple(range(seed, seed + episodes))


def consecutive_runs(seeds: Sequence[int]) -> list[tuple[int, ...]]:
    """``seeds`` (sorted, unique) cut where a seed is skipped: [1, 2, 4] -> [(1, 2), (4,)]."""
    runs: list[list[int]] = []
    for seed in sorted(set(seeds)):
        if runs and seed == runs[-1][-1] + 1:
            runs[-1].append(seed)
        else:
            runs.append([seed])
    return [tuple(run) for run in runs]


def plan_tasks(
    policies: Sequence[PolicyEntry],
    noises: Sequence[str],
    pending: Mapping[tuple[str, str], Sequence[int]],
    batch_size: int,
) -> list[Task]:
    """Batches of at most ``batch_size`` consecutive pending seeds per condition.

    ``pending[(label, noise)]`` are the seeds still to run (a condition missing from it has
    none). Tasks are interleaved over conditions (batch 0 of every condition, then batch 1, ...)
    so a sweep cut short has covered every condition about equally.
    """
    if batch_size < 1:
        raise ConfigError(f"--batch-size must be >= 1, got {batch_size}")
    per_condition: list[list[tuple[PolicyEntry, str, tuple[int, ...]]]] = []
    for policy in policies:
        for noise in noises:
            batches = []
            for run in consecutive_runs(pending.get((policy.label, noise), ())):
                for start in range(0, len(run), batch_size):
                    batches.append((policy, noise, run[start : start + batch_size]))
            per_condition.append(batches)
    tasks: list[Task] = []
    for round_index in range(max((len(b) for b in per_condition), default=0)):
        for batches in per_condition:
            if round_index < len(batches):
                policy, noise, seeds = batches[round_index]
                tasks.append(Task(len(tasks), policy, noise, seeds))
    return tasks


def effective_batch_size(pending: int, workers: int, batch_size: int) -> int:
    """``batch_size``, made smaller when the sweep is too small to give every worker a task.

    A sweep of 4 episodes on 2 workers runs as 2 tasks of 2, not 1 task of 4 (one stack
    bring-up, ~4 s, buys a second stack working in parallel).
    """
    if pending <= 0:
        return batch_size
    return max(1, min(batch_size, math.ceil(pending / max(workers, 1))))


# -- the output folder ----------------------------------------------------------------------


def bag_folder(out: Path, label: str, noise: str) -> Path:
    """Where the finished bags of one condition live."""
    return Path(out) / "bags" / label / noise


def log_folder(out: Path, task: Task) -> Path:
    """Node logs of one task."""
    return Path(out) / "logs" / task.policy.label / task.noise / f"seeds{task.seeds[0]}-{task.seeds[-1]}"


def bag_pattern(seed: int) -> str:
    """Glob of the bag of episode seed ``seed`` (``<policy>_<noise>_seed<seed>_ep<id>``)."""
    return f"*_seed{seed}_ep[0-9]*"
