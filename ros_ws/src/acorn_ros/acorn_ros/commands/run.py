"""``acorn run``: whole episodes through the ROS 2 stack (sim -> policy -> noise -> sim)."""

from __future__ import annotations

import argparse
from pathlib import Path

from acorn.launcher.config import RunConfig
from acorn.launcher.options import add_run_options, run_values


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "run",
        help="run episodes through the ROS 2 nodes in an isolated ROS domain",
        description="Start sim_bridge_node, acorn_policy_node, noise_injector_node and safety_monitor_node "
        "as separate processes in a free ROS domain (discovery limited to localhost), run the episodes "
        "(episode i uses seed S+i) and print a summary. Ctrl-C stops every node cleanly.",
    )
    add_run_options(parser, required=("policy",))  # RunConfig's fields: type, default and help
    parser.add_argument("--log-dir", type=Path, default=None, help="node logs (default: a new temp folder)")
    parser.add_argument("--summary-json", type=Path, default=None, help="also write the outcomes as JSON here")
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from acorn_ros.launcher.run import run

    config = RunConfig(**run_values(args))
    return int(run(config, log_dir=args.log_dir, summary_json=args.summary_json))
