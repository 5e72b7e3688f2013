"""ACT (LeRobot-compatible), the ACORN objective, checkpoints, training and rollout.

``from acorn.policy import load_policy`` gives the deployable policy for a checkpoint folder
(ours or LeRobot's) or ``"expert"``. Names that need torch are imported on first use, so
``import acorn.policy`` stays cheap.
"""

from __future__ import annotations

import importlib
from typing import Any

from acorn.policy.configuration_act import ACTConfig as ACTConfig  # re-exported

_LAZY = {
    "ACTPolicy": "acorn.policy.modeling_act",
    "ACTRuntime": "acorn.policy.runtime",
    "EpisodeResult": "acorn.policy.rollout",
    "StepRecord": "acorn.policy.rollout",
    "load_act_policy": "acorn.policy.checkpoint",
    "load_checkpoint": "acorn.policy.checkpoint",
    "load_policy": "acorn.policy.checkpoint",
    "run_episode": "acorn.policy.rollout",
    "save_checkpoint": "acorn.policy.checkpoint",
}

__all__ = sorted(["ACTConfig", *_LAZY])


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'acorn.policy' has no attribute {name!r}")
