"""The paper's safety metrics: per-step terms online, episode aggregation offline.

* :class:`TrainingReferences` (from :mod:`acorn.data.references`): what a policy is compared to.
* :class:`OnlineSafetyMonitor`: AM-J / AM-E / TDL terms one control step at a time.
* :class:`EpisodeRecord` and :func:`score_episodes`: SR, ACR, ACR-F, AM-J, AM-E, TDL per
  (policy, noise) group; :mod:`acorn.safety.report` prints and plots them.
"""

from acorn.data.references import TrainingReferences
from acorn.safety.joints import JOINT_GROUPS
from acorn.safety.monitor import (
    OnlineSafetyMonitor,
    StepTerms,
    action_jumps,
    brute_force_nearest,
    jump_spikes,
    nearest_distances,
)
from acorn.safety.records import ACTION_SIGNALS, ActionSignal, EpisodeRecord
from acorn.safety.scoring import EpisodeTerms, GroupScore, ScoreResult, episode_terms, score_episodes

__all__ = [
    "ACTION_SIGNALS",
    "JOINT_GROUPS",
    "ActionSignal",
    "EpisodeRecord",
    "EpisodeTerms",
    "GroupScore",
    "OnlineSafetyMonitor",
    "ScoreResult",
    "StepTerms",
    "TrainingReferences",
    "action_jumps",
    "brute_force_nearest",
    "episode_terms",
    "jump_spikes",
    "nearest_distances",
    "score_episodes",
]
