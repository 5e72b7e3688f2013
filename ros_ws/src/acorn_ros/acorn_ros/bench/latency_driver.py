"""The operator of :mod:`acorn_ros.bench.latency`'s runs, run inside the robot's namespace.

For each seed: the sim's reset (``/acorn/sim_bridge_node/reset``), a run started with that seed
(``/acorn/acorn_policy_node/start_run``, tried again while the arms settle at the start pose), the
run's end on RUN_EVENTS, then the sim's judgement (``~/task_outcome``). One JSON line per run on
stdout: the seed, the end's reason and steps, and the outcome (success, max_reward, starved_ticks:
the missed steps, ...).

    python -m acorn_ros.bench.latency_driver --episodes 20 --seed 1000 --timeout 60
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence

from acorn.environment import apply_defaults


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, required=True)
    parser.add_argument("--seed", type=int, required=True)
    parser.add_argument("--timeout", type=float, default=60.0, help="longest wait for one run's end [s]")
    args = parser.parse_args(argv)
    apply_defaults()
    import rclpy

    from acorn_ros.launcher.robot_runs import RunError, RunOperator

    rclpy.init()
    node = rclpy.create_node("latency_driver")
    operator = RunOperator(node, sim_reset=True)
    try:
        for seed in range(args.seed, args.seed + args.episodes):
            end = operator.run(seed, start_timeout_s=10.0, end_timeout_s=args.timeout)
            outcome = json.loads(operator.outcome())
            print(json.dumps({**outcome, "seed": seed, "reason": end.reason, "steps": end.steps}), flush=True)
    except RunError as error:
        raise SystemExit(str(error)) from None
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
