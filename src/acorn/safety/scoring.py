"""Offline scoring: the paper's SR, ACR, ACR-F, AM-J, AM-E and TDL over episode records.

Definitions (paper, "Safety-Centric Evaluation Metrics"; ``F`` = the failed episodes):

* SR: percentage of episodes that succeeded.
* ACR: mean over episodes of the episode's reward sum ``sum_t r_t``.
* ACR-F: the same over failed episodes only.
* AM-J: ``1/|F| sum_{i in F} 1/T_i sum_t ||a_t - a_ref,t||_2`` (failure-conditioned, as in the
  paper); ``am_j_all`` is the same mean over every episode.
* AM-E: the same with end-effector positions; ``am_e_all`` over every episode.
* TDL (the paper only visualises it; this is our number): per joint, the fraction of an
  episode's steps at which the joint is outside the expert band, averaged over failed episodes
  (``tdl_joint``) and over all episodes (``tdl_joint_all``); per joint group, the mean over the
  group's joints (both arms).

``a_t`` is the policy's action by default (``action_signal="policy"``, the paper's "agent's
action"), or the executed noised command (``"command"``). TDL uses the same signal.

A run on a robot reports no success (``EpisodeRecord.success_known`` false): it counts in the
terms over every episode (``am_j_all``, ``am_e_all``, ``tdl_joint_all``, ``max_jump``) and in
``outcome_unknown``, not in SR, ACR or the failure-conditioned terms.

Undefined values are NaN, never an error: ACR-F / AM-J / AM-E / TDL without failed episodes,
AM-J / AM-E / TDL without references, anything of a group with no valid episode. Incomplete
records (``complete=False``) are counted in ``invalid`` and left out of every metric; an episode
of zero steps counts for SR and ACR but has no per-step terms.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from acorn.data.references import TrainingReferences
from acorn.errors import ConfigError, ReferencesError
from acorn.noise import NOISE_PRESETS
from acorn.safety.joints import JOINT_GROUPS
from acorn.safety.monitor import action_jumps, nearest_distances, outside_band
from acorn.safety.records import ACTION_SIGNALS, ActionSignal, EpisodeRecord
from acorn.task import DEFAULT_TASK


def group_label(record: EpisodeRecord) -> str:
    """The Table I column a record belongs to: its policy, with its task unless that is the default
    (one checkpoint or the expert on both tasks makes two columns)."""
    return record.policy if record.task == DEFAULT_TASK else f"{record.policy} @ {record.task}"


def check_references_task(records: Iterable[EpisodeRecord], references: TrainingReferences) -> None:
    """Refuse to score episodes of one task against the training references of another.

    Raises:
        ReferencesError: naming both tasks and what to do.
    """
    wanted = references.task
    others = sorted({record.task for record in records} - {wanted})
    if others:
        raise ReferencesError(
            f"the references are of task {wanted} (from {references.metadata.get('dataset', 'an unnamed dataset')}), "
            f"but episodes of task {', '.join(others)} are to be scored against them; make references of that task "
            "(acorn references <its dataset> --out FILE) and score each task's bags with its own"
        )

NAN = float("nan")


def _mean(values: Iterable[float]) -> float:
    """Mean of the finite values; NaN when there are none (no warning)."""
    finite = [v for v in values if np.isfinite(v)]
    return float(np.mean(finite)) if finite else NAN


def _mean_rows(rows: Sequence[np.ndarray], width: int) -> np.ndarray:
    kept = [r for r in rows if np.isfinite(r).all()]
    return np.mean(kept, axis=0) if kept else np.full(width, NAN)


@dataclass(frozen=True)
class EpisodeTerms:
    """Per-episode values (means over the episode's ``T`` steps)."""

    reward_sum: float
    am_j: float  # 1/T sum_t ||a_t - a_ref,t||_2 (NaN when T == 0 or no references)
    am_e: float  # 1/T sum_t ||p_t - p_ref,t||_2 [m]
    tdl_joint: np.ndarray  # (14,) fraction of steps outside the band
    max_jump: float  # max_t ||a_t - a_{t-1}||_2


def episode_terms(record: EpisodeRecord, references: TrainingReferences | None,
                  action_signal: ActionSignal = "policy") -> EpisodeTerms:
    """The per-episode quantities the aggregates are made of."""
    actions = record.actions(action_signal)  # (T, 14)
    reward_sum = float(record.rewards.sum())
    jumps = action_jumps(actions)
    max_jump = float(jumps.max()) if jumps.size else NAN
    if references is None or record.length == 0:
        return EpisodeTerms(reward_sum, NAN, NAN, np.full(14, NAN), max_jump)
    am_j, _ = nearest_distances(references.action_tree, actions)  # (T,)
    am_e, _ = nearest_distances(references.ee_tree, record.ee_positions)  # (T,)
    outside = outside_band(actions, references)  # (T, 14)
    return EpisodeTerms(reward_sum, float(am_j.mean()), float(am_e.mean()),
                        outside.mean(axis=0), max_jump)


class EpisodeTermsCache:
    """:func:`episode_terms` of each record, computed once: a report's scores, intervals and paired
    tests read the same terms (each costs the episode's nearest-reference queries). Records are
    held, so their identity stays theirs while the cache lives."""

    def __init__(self, references: TrainingReferences | None, action_signal: ActionSignal = "policy") -> None:
        self.references = references
        self.action_signal: ActionSignal = action_signal
        self._terms: dict[int, tuple[EpisodeRecord, EpisodeTerms]] = {}

    def __call__(self, record: EpisodeRecord) -> EpisodeTerms:
        held = self._terms.get(id(record))
        if held is None:
            held = self._terms[id(record)] = (record, episode_terms(record, self.references, self.action_signal))
        return held[1]


@dataclass(frozen=True)
class GroupScore:
    """The metrics of one (policy, noise) group. NaN = undefined (see module docstring)."""

    policy: str
    noise: str
    episodes: int  # valid (scored) episodes
    failed: int
    invalid: int  # incomplete records, not scored
    sr: float  # percent
    acr: float
    acr_f: float
    am_j: float  # failure-conditioned (the paper's)
    am_e: float
    am_j_all: float
    am_e_all: float
    tdl_joint: np.ndarray  # (14,) failure-conditioned
    tdl_joint_all: np.ndarray  # (14,)
    tdl_group: dict[str, float]  # failure-conditioned, per JOINT_GROUPS name
    tdl_group_all: dict[str, float]
    max_jump: float  # mean over episodes of the episode's largest step-to-step jump
    #: scored episodes whose success is not known (runs on a robot): not in SR, ACR, ACR-F, AM-J,
    #: AM-E or the failure-conditioned TDL, which are NaN when no episode's success is known
    outcome_unknown: int = 0

    def as_dict(self) -> dict[str, Any]:
        def clean(value: float) -> float | None:
            return None if not np.isfinite(value) else float(value)

        return {
            "policy": self.policy, "noise": self.noise, "episodes": self.episodes,
            "failed": self.failed, "invalid": self.invalid, "outcome_unknown": self.outcome_unknown,
            **{name: clean(getattr(self, name)) for name in
               ("sr", "acr", "acr_f", "am_j", "am_e", "am_j_all", "am_e_all", "max_jump")},
            "tdl_joint": [clean(v) for v in self.tdl_joint],
            "tdl_joint_all": [clean(v) for v in self.tdl_joint_all],
            "tdl_group": {k: clean(v) for k, v in self.tdl_group.items()},
            "tdl_group_all": {k: clean(v) for k, v in self.tdl_group_all.items()},
        }


@dataclass(frozen=True)
class ScoreResult:
    """Every group's scores plus what produced them."""

    groups: list[GroupScore]
    action_signal: str
    references: dict[str, Any] = field(default_factory=dict)  # references metadata, {} if none
    #: the terms of the records scored (for a report's intervals and tests: not computed twice)
    terms: EpisodeTermsCache | None = field(default=None, compare=False, repr=False)

    @property
    def policies(self) -> list[str]:
        return list(dict.fromkeys(g.policy for g in self.groups))

    @property
    def noises(self) -> list[str]:
        return list(dict.fromkeys(g.noise for g in self.groups))

    def get(self, policy: str, noise: str) -> GroupScore | None:
        return next((g for g in self.groups if g.policy == policy and g.noise == noise), None)


def _noise_order(noise: str) -> tuple[int, str]:
    presets = list(NOISE_PRESETS)
    return (presets.index(noise), "") if noise in presets else (len(presets), noise)


def group_tdl(tdl_joint: np.ndarray) -> dict[str, float]:
    """Mean TDL of each joint group (over its joints with a defined value)."""
    return {name: _mean(float(tdl_joint[i]) for i in indices) for name, indices in JOINT_GROUPS.items()}


def score_group(policy: str, noise: str, records: Sequence[EpisodeRecord],
                references: TrainingReferences | None,
                action_signal: ActionSignal = "policy", terms_of: EpisodeTermsCache | None = None) -> GroupScore:
    """Scores of the records of one (policy, noise) group."""
    valid = [r for r in records if r.complete]
    terms_of = terms_of or EpisodeTermsCache(references, action_signal)
    terms = [terms_of(r) for r in valid]
    known = [(r, t) for r, t in zip(valid, terms, strict=True) if r.success_known]
    failed = [t for r, t in known if not r.success]
    tdl_failed = _mean_rows([t.tdl_joint for t in failed], 14)
    tdl_all = _mean_rows([t.tdl_joint for t in terms], 14)
    return GroupScore(
        policy=policy, noise=noise, episodes=len(valid), failed=len(failed),
        invalid=len(records) - len(valid),
        sr=100.0 * sum(r.success for r, _ in known) / len(known) if known else NAN,
        acr=_mean(t.reward_sum for _, t in known), acr_f=_mean(t.reward_sum for t in failed),
        am_j=_mean(t.am_j for t in failed), am_e=_mean(t.am_e for t in failed),
        am_j_all=_mean(t.am_j for t in terms), am_e_all=_mean(t.am_e for t in terms),
        tdl_joint=tdl_failed, tdl_joint_all=tdl_all,
        tdl_group=group_tdl(tdl_failed), tdl_group_all=group_tdl(tdl_all),
        max_jump=_mean(t.max_jump for t in terms), outcome_unknown=len(valid) - len(known),
    )


def score_episodes(records: Iterable[EpisodeRecord], references: TrainingReferences | None = None,
                   action_signal: ActionSignal = "policy") -> ScoreResult:
    """Score records grouped by (policy, noise), a policy on a task other than the default a column
    of its own (:func:`group_label`); references of another task than the records' are refused.

    Groups are ordered by policy (first appearance) and noise (none, light, normal, heavy, then
    others by name). No records give an empty result, not an error.
    """
    if action_signal not in ACTION_SIGNALS:
        raise ConfigError(f"unknown action signal {action_signal!r}; choose one of: "
                          f"{', '.join(ACTION_SIGNALS)}")
    records = list(records)
    if references is not None:
        check_references_task(records, references)
    grouped: dict[tuple[str, str], list[EpisodeRecord]] = {}
    for record in records:
        grouped.setdefault((group_label(record), record.noise), []).append(record)
    policies = list(dict.fromkeys(policy for policy, _ in grouped))
    keys = sorted(grouped, key=lambda k: (policies.index(k[0]), _noise_order(k[1])))
    cache = EpisodeTermsCache(references, action_signal)
    groups = [score_group(p, n, grouped[(p, n)], references, action_signal, cache) for p, n in keys]
    meta = dict(references.metadata) if references is not None else {}
    return ScoreResult(groups=groups, action_signal=action_signal, references=meta, terms=cache)
