"""``acorn rollout``: run a policy in the in-process sim (no ROS) and print success and reward."""

from __future__ import annotations

import argparse
import time

from acorn.errors import ConfigError
from acorn.noise import NOISE_PRESETS
from acorn.policy.device import DEVICE_CHOICES, DEVICE_HELP, device_spec
from acorn.task import DEFAULT_TASK, EPISODE_STEPS, TASK_NAMES


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "rollout", help="run a policy (checkpoint folder or 'expert') in the sim, print success and reward"
    )
    parser.add_argument("--policy", required=True, help="checkpoint folder (ours or LeRobot's) or 'expert'")
    parser.add_argument("--task", choices=TASK_NAMES, default=DEFAULT_TASK, help=f"ALOHA task (default {DEFAULT_TASK})")
    parser.add_argument("--episodes", type=int, default=10, help="number of episodes (default 10)")
    parser.add_argument("--noise", default="none", choices=list(NOISE_PRESETS), type=str.lower,
                        help="noise preset: p and sigma of the paper's Gaussian action noise (default none)")
    parser.add_argument("--seed", type=int, default=0,
                        help="seed of the first episode; episode i uses seed+i for the sim and the noise")
    parser.add_argument("--max-steps", type=int, default=EPISODE_STEPS, help="control steps per episode")
    parser.add_argument("--temporal-ensemble-coeff", type=float, default=None,
                        help="run an ACT with temporal ensembling weights exp(-m*i) (replans every step)")
    parser.add_argument("--device", type=device_spec, default="cpu", metavar="|".join(DEVICE_CHOICES),
                        help=f"{DEVICE_HELP}; the scripted expert runs on the CPU, but a GPU torch does not see "
                             "is refused for it too")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from acorn.noise import NoiseSpec
    from acorn.policy.checkpoint import load_policy
    from acorn.policy.rollout import run_episode
    from acorn.sim import AlohaSim, SimConfig

    if args.episodes < 1:
        raise ConfigError(f"--episodes must be >= 1, got {args.episodes}")
    if args.seed < 0:
        raise ConfigError(f"--seed must be >= 0, got {args.seed}")
    spec = NoiseSpec.parse(args.noise)
    if args.policy != "expert":
        from acorn.policy.config_files import check_policy_task

        check_policy_task(args.policy, args.task)
    overrides = {}
    if args.temporal_ensemble_coeff is not None:
        overrides = {"temporal_ensemble_coeff": args.temporal_ensemble_coeff, "n_action_steps": 1}
    policy = load_policy(args.policy, device=args.device, task=args.task, **overrides)
    successes = 0
    rewards: list[int] = []
    started = time.perf_counter()
    # Only the frames the policy looks at are rendered (same actions, a fraction of the time).
    image_period = int(getattr(policy, "image_period", 1))
    with AlohaSim(SimConfig(task=args.task, max_steps=args.max_steps, image_period=image_period)) as sim:
        for i in range(args.episodes):
            seed = args.seed + i
            result = run_episode(sim, policy, spec, seed)
            successes += result.success
            rewards.append(result.max_reward)
            refused = sum(s.refused is not None for s in result.steps)
            noised = sum(s.noise_activated for s in result.steps)
            print(f"episode {i:3d} seed {seed:6d}: success={int(result.success)} max_reward={result.max_reward} "
                  f"steps={result.num_steps} noised_steps={noised} refused_commands={refused}", flush=True)
    elapsed = time.perf_counter() - started
    print(f"summary: policy={args.policy} task={args.task} noise={spec.name} episodes={args.episodes} "
          f"success_rate={successes / args.episodes:.3f} ({successes}/{args.episodes}) "
          f"mean_max_reward={sum(rewards) / len(rewards):.2f} wall={elapsed:.1f}s")
    return 0
