"""Replaying a plan through the joint-position sim: the demonstration a dataset stores."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from acorn.errors import ConfigError
from acorn.expert.planner import ExpertPlan
from acorn.sim import MAX_REWARD, AlohaSim, Observation, SimConfig


@dataclass(frozen=True)
class Replay:
    """What the joint sim did with a plan's commands.

    Attributes:
        rewards: ``(n,)`` reward stage per step taken (n <= T; fewer when the episode ended on
            success).
        joint_positions: ``(n + 1, 14)`` observed joint positions from the reset on.
        success: the reward reached 4 (transfer: the cube held by the left gripper off the
            table; insertion: the peg touches the pin in the socket).
        observations: every observation from the reset on, when asked for (else empty).
    """

    rewards: np.ndarray
    joint_positions: np.ndarray
    success: bool
    observations: list[Observation] = field(default_factory=list)

    @property
    def max_reward(self) -> int:
        return int(self.rewards.max()) if self.rewards.size else 0


def replay_plan(
    plan: ExpertPlan,
    seed: int,
    sim: AlohaSim | None = None,
    *,
    keep_observations: bool = False,
) -> Replay:
    """Reset ``sim`` to ``seed`` and step it through ``plan.actions`` until done.

    ``sim`` defaults to a state-only sim of the plan's task that runs the whole plan (no early
    end on success). The seed must be the plan's: its object poses are checked against the reset's.
    """
    owned = sim is None
    if sim is None:
        sim = AlohaSim(
            SimConfig(task=plan.task, render_images=False, end_on_success=False, max_steps=len(plan.actions))
        )
    elif sim.config.task != plan.task:
        raise ConfigError(f"plan is for task {plan.task!r} but the sim runs {sim.config.task!r}")
    try:
        observation = sim.reset(seed)
        if not np.array_equal(observation.object_pose, plan.object_pose):
            raise ConfigError(
                f"plan is for object pose {plan.object_pose.tolist()}, but seed {seed} gives "
                f"{observation.object_pose.tolist()}; replay a plan with the seed it was made for"
            )
        observations = [observation] if keep_observations else []
        joints = [observation.qpos]
        rewards = []
        for action in plan.actions:
            result = sim.step(action)
            rewards.append(result.reward)
            joints.append(result.observation.qpos)
            if keep_observations:
                observations.append(result.observation)
            if result.done:
                break
    finally:
        if owned:
            sim.close()
    rewards_array = np.array(rewards, dtype=np.int64)
    return Replay(rewards_array, np.stack(joints), bool((rewards_array == MAX_REWARD).any()), observations)
