"""The paper's safety metrics: per-step terms online, episode aggregation offline.

* :class:`TrainingReferences` (from :mod:`acorn.data.references`): what a policy is compared to.
* :class:`OnlineSafetyMonitor`: AM-J / AM-E / TDL terms one control step at a time.
* :class:`EpisodeRecord` and :func:`score_episodes`: SR, ACR, ACR-F, AM-J, AM-E, TDL per
  (policy, noise) group; :mod:`acorn.safety.report` prints and plots them.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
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

# Loaded on first use: reading a bag needs only acorn.safety.records, and the monitor (numba) and
# the references (scipy) took 1.0 s to import in every launcher that checked a bag.
_MODULES: dict[str, str] = {
    "TrainingReferences": "acorn.data.references",
    "JOINT_GROUPS": "acorn.safety.joints",
    **dict.fromkeys(
        ("OnlineSafetyMonitor", "StepTerms", "action_jumps", "brute_force_nearest", "jump_spikes", "nearest_distances"),
        "acorn.safety.monitor",
    ),
    **dict.fromkeys(("ACTION_SIGNALS", "ActionSignal", "EpisodeRecord"), "acorn.safety.records"),
    **dict.fromkeys(("EpisodeTerms", "GroupScore", "ScoreResult", "episode_terms", "score_episodes"), "acorn.safety.scoring"),
}


def __getattr__(name: str) -> Any:
    module = _MODULES.get(name)
    if module is None:
        raise AttributeError(f"module 'acorn.safety' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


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
