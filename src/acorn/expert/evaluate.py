"""Measure the scripted expert: replay success over seeds, TCP tracking error, planning time.

Run: ``python -m acorn.expert.evaluate --episodes 100 [--first-seed 0] [--task insertion]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from acorn.errors import ConfigError
from acorn.expert.planner import plan_episode
from acorn.expert.replay import replay_plan
from acorn.task import DEFAULT_TASK, TASK_NAMES


@dataclass(frozen=True)
class ExpertReport:
    """Results over a range of seeds."""

    seeds: list[int]
    successes: list[bool]
    max_rewards: list[int]
    mean_tracking_error: float  # [m], over all steps, both arms, all episodes
    max_tracking_error: float  # [m]
    plan_seconds: list[float]
    replay_seconds: list[float]

    @property
    def success_rate(self) -> float:
        return float(np.mean(self.successes))

    @property
    def failed_seeds(self) -> list[int]:
        return [seed for seed, ok in zip(self.seeds, self.successes, strict=True) if not ok]

    def summary(self) -> str:
        plan_ms = 1000.0 * np.array(self.plan_seconds)
        replay_ms = 1000.0 * np.array(self.replay_seconds)
        failed = ", ".join(
            f"{seed} (max reward {reward})"
            for seed, ok, reward in zip(self.seeds, self.successes, self.max_rewards, strict=True)
            if not ok
        )
        return "\n".join(
            [
                f"episodes: {len(self.seeds)} (seeds {self.seeds[0]}..{self.seeds[-1]})",
                f"replay success: {sum(self.successes)}/{len(self.seeds)} = {100 * self.success_rate:.1f} %",
                f"failed seeds: {failed or 'none'}",
                f"TCP tracking error in the mocap pass: mean {1000 * self.mean_tracking_error:.2f} mm, "
                f"max {1000 * self.max_tracking_error:.1f} mm",
                f"planning (mocap pass, no rendering): mean {plan_ms.mean():.0f} ms, max {plan_ms.max():.0f} ms per episode",
                f"replay (joint sim, no rendering): mean {replay_ms.mean():.0f} ms per episode",
            ]
        )


def evaluate(seeds: Sequence[int], task: str = DEFAULT_TASK) -> ExpertReport:
    """Plan and replay (full 400 steps, no rendering) each seed of ``task``."""
    successes, rewards, plan_s, replay_s = [], [], [], []
    error_sum, error_count, error_max = 0.0, 0, 0.0
    for seed in seeds:
        start = time.perf_counter()
        plan = plan_episode(seed, task=task)
        plan_s.append(time.perf_counter() - start)
        start = time.perf_counter()
        replay = replay_plan(plan, seed)
        replay_s.append(time.perf_counter() - start)
        successes.append(replay.success)
        rewards.append(replay.max_reward)
        error = plan.tracking_error  # (T, 2)
        error_sum += float(error.sum())
        error_count += error.size
        error_max = max(error_max, float(error.max()))
    return ExpertReport(list(seeds), successes, rewards, error_sum / error_count, error_max, plan_s, replay_s)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m acorn.expert.evaluate", description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100, help="number of seeds (default 100)")
    parser.add_argument("--first-seed", type=int, default=0, help="first seed (default 0)")
    parser.add_argument("--task", choices=TASK_NAMES, default=DEFAULT_TASK, help=f"ALOHA task (default {DEFAULT_TASK})")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        raise ConfigError(f"--episodes must be positive, got {args.episodes}")
    report = evaluate(range(args.first_seed, args.first_seed + args.episodes), args.task)
    print(report.summary())
    return 0


if __name__ == "__main__":
    sys.exit(main())
