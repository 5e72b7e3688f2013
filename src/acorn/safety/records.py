"""One evaluated episode, as scoring needs it (produced by rollouts and by the bag reader)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from acorn.errors import ConfigError
from acorn.task import DEFAULT_TASK

#: Which 14-D stream is the paper's ``a_t``: ``"policy"`` = the policy's action (the paper's "the
#: agent's action", before noise; the default), ``"command"`` = the executed, noised command.
ActionSignal = Literal["policy", "command"]
ACTION_SIGNALS: tuple[str, ...] = ("policy", "command")


@dataclass
class EpisodeRecord:
    """Everything scoring needs about one episode of ``T`` control steps.

    Row ``t`` belongs to control step ``t``: the observation at ``t`` (``qpos``, ``ee_positions``),
    the policy's action answering it, the command the sim executed after noise, and the reward
    of the transition that command caused. An episode that ended early is simply shorter.

    Attributes:
        policy: policy label (checkpoint name or ``"expert"``).
        noise: noise preset name (``none``/``light``/``normal``/``heavy``/``custom``).
        seed: the episode's seed.
        success: the task was solved.
        rewards: ``(T,)`` per-step reward (contact stage 0-4); ACR sums them.
        policy_actions: ``(T, 14)`` the policy's actions.
        commands: ``(T, 14)`` the executed (noised) commands.
        ee_positions: ``(T, 6)`` left xyz, right xyz [m] at each step's observation.
        qpos: ``(T, 14)`` joint state at each step's observation.
        complete: False when the episode is not trustworthy (a node died, the bag was not
            closed and lost data, ...); such records are counted but never scored.
        info: free-form extras (episode id, bag path, end reason, ...).
        task: the ALOHA task of the episode (a bag's metadata names it; older bags: the default).
        success_known: False for a run on a robot, which reports no task success (``success`` is
            then False and ``rewards`` zeros, meaning nothing): scoring leaves such records out of
            SR, ACR and the failure-conditioned terms, and keeps them in the terms over every episode.
    """

    policy: str
    noise: str
    seed: int
    success: bool
    rewards: np.ndarray
    policy_actions: np.ndarray
    commands: np.ndarray
    ee_positions: np.ndarray
    qpos: np.ndarray
    complete: bool = True
    info: dict[str, Any] = field(default_factory=dict)
    task: str = DEFAULT_TASK
    success_known: bool = True

    def __post_init__(self) -> None:
        self.rewards = np.asarray(self.rewards, dtype=np.float64).reshape(-1)
        steps = self.rewards.shape[0]
        for name, width in (("policy_actions", 14), ("commands", 14), ("ee_positions", 6),
                            ("qpos", 14)):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.size == 0:
                value = value.reshape(0, width)
            if value.ndim == 3 and name == "ee_positions":  # (T, 2, 3) -> (T, 6)
                value = value.reshape(value.shape[0], -1)
            if value.shape != (steps, width):
                raise ConfigError(f"episode seed {self.seed}: {name} has shape {value.shape}, "
                                  f"expected ({steps}, {width}) to match {steps} rewards")
            setattr(self, name, value)

    @property
    def length(self) -> int:
        """``T``, control steps."""
        return int(self.rewards.shape[0])

    def actions(self, signal: ActionSignal = "policy") -> np.ndarray:
        """The ``(T, 14)`` stream that is ``a_t`` for the metrics."""
        if signal == "policy":
            return self.policy_actions
        if signal == "command":
            return self.commands
        raise ConfigError(f"unknown action signal {signal!r}; choose one of: {', '.join(ACTION_SIGNALS)}")


@dataclass(frozen=True)
class Duplicate:
    """A record left out because an earlier one is the same episode (same policy, noise, seed)."""

    kept: EpisodeRecord
    dropped: EpisodeRecord

    @property
    def same_result(self) -> bool:
        """Both recordings hold the same outcome and values (a copied bag, or a lockstep re-run)."""
        a, b = self.kept, self.dropped
        return (a.success == b.success and a.length == b.length and bool(np.array_equal(a.rewards, b.rewards))
                and bool(np.array_equal(a.policy_actions, b.policy_actions)))


def episode_identity(record: EpisodeRecord) -> tuple[str, str, int]:
    """What makes two records the same episode: lockstep replays a seed's noise draws exactly,
    so a (policy, noise, seed) scored twice weighs that episode twice in every mean."""
    return (record.policy, record.noise, record.seed)


def unique_episodes(records: list[EpisodeRecord]) -> tuple[list[EpisodeRecord], list[Duplicate]]:
    """The records with each episode once (the first of each identity, in the given order), and
    the duplicates left out. A complete record is preferred to an incomplete one of the same
    episode."""
    first: dict[tuple[str, str, int], int] = {}
    kept: list[EpisodeRecord] = []
    duplicates: list[Duplicate] = []
    for record in records:
        key = episode_identity(record)
        if key not in first:
            first[key] = len(kept)
            kept.append(record)
            continue
        earlier = kept[first[key]]
        if record.complete and not earlier.complete:  # keep the one that can be scored
            kept[first[key]], record, earlier = record, earlier, record
        duplicates.append(Duplicate(kept=earlier, dropped=record))
    return kept, duplicates
