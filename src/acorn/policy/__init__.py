"""ACT (LeRobot-compatible), the ACORN objective, checkpoints, training and rollout."""

from acorn.policy.configuration_act import ACTConfig

__all__ = ["ACTConfig"]
