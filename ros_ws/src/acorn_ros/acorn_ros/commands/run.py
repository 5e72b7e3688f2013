"""``acorn run``: whole episodes through the ROS 2 stack (sim -> policy -> noise -> sim)."""

from __future__ import annotations

import argparse
from pathlib import Path

from acorn.deploy.modes import MODES
from acorn.deploy.scheduling import DEFAULT_PRIORITY
from acorn.launcher.config import RunConfig
from acorn.noise import NOISE_PRESETS
from acorn.task import EPISODE_STEPS, IMAGE_SIZE
from acorn.topics import NAMESPACE


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "run",
        help="run episodes through the ROS 2 nodes in an isolated ROS domain",
        description="Start sim_bridge_node, acorn_policy_node, noise_injector_node and safety_monitor_node "
        "as separate processes in a free ROS domain (discovery limited to localhost), run the episodes "
        "(episode i uses seed S+i) and print a summary. Ctrl-C stops every node cleanly.",
    )
    parser.add_argument("--policy", required=True, help="checkpoint folder (ours or LeRobot's) or 'expert'")
    parser.add_argument("--noise", default="none", metavar="LEVEL",
                        help=f"noise preset ({', '.join(NOISE_PRESETS)}) or a custom level p=P,sigma=S, e.g. p=0.25,sigma=0.05")
    parser.add_argument("--episodes", type=int, default=1, help="number of episodes (default 1)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first episode (default 0)")
    parser.add_argument("--mode", default="lockstep", choices=list(MODES), help="default lockstep")
    parser.add_argument("--bag-dir", type=Path, default=Path("bags"), help="where the monitor writes bags (default bags/)")
    parser.add_argument("--no-record", action="store_true", help="do not start the safety monitor (no bag)")
    parser.add_argument("--references", type=Path, default=None, help="training-references file for the monitor")
    parser.add_argument(
        "--image-size", type=int, nargs=2, metavar=("H", "W"), default=IMAGE_SIZE, help="camera frame size [px]"
    )
    parser.add_argument("--max-steps", type=int, default=EPISODE_STEPS, help="control steps per episode")
    parser.add_argument(
        "--image-period", type=int, default=None,
        help="the sim renders a camera frame every N steps (default: in lockstep a chunking policy's n_action_steps, "
        "the only frames it looks at; else 1)",
    )
    parser.add_argument(
        "--cpu-threads", type=int, default=None,
        help="threads of each node's torch/OpenMP/OpenBLAS (default: their own, one per core)",
    )
    parser.add_argument("--domain-id", type=int, default=None,
                        help="use this ROS domain as it is, without checking that it is free (to watch the run with "
                        "your own tools); default: a free one is leased")
    parser.add_argument("--namespace", default=NAMESPACE,
                        help="ROS namespace of the stack's nodes and topics; stacks in different namespaces can share "
                        "a domain (--domain-id)")
    parser.add_argument("--realtime-priority", type=int, default=DEFAULT_PRIORITY, metavar="P",
                        help="real time: the sim's SCHED_FIFO priority, as a robot controller's (0: normal scheduling; "
                        "needs CAP_SYS_NICE, else the sim warns and runs normally)")
    parser.add_argument("--composed", action="store_true",
                        help="lockstep: the sim, policy and noise nodes in one process with one executor (each still its "
                        "own node, as ROS 2 composition does), the monitor in its own; fewer process wake-ups per step")
    parser.add_argument("--log-dir", type=Path, default=None, help="node logs (default: a new temp folder)")
    parser.add_argument("--summary-json", type=Path, default=None, help="also write the outcomes as JSON here")
    parser.add_argument(
        "--startup-timeout", type=float, default=60.0, help="seconds the nodes may take to come up (default 60)"
    )
    parser.add_argument(
        "--stall-timeout", type=float, default=60.0, help="an episode with no step for this long is invalid (default 60)"
    )
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from acorn_ros.launcher.run import run

    config = RunConfig(
        policy=args.policy,
        noise=args.noise,
        episodes=args.episodes,
        seed=args.seed,
        mode=args.mode,
        image_size=(args.image_size[0], args.image_size[1]),
        max_steps=args.max_steps,
        record=not args.no_record,
        bag_dir=args.bag_dir,
        references=args.references,
        domain_id=args.domain_id,
        startup_timeout_s=args.startup_timeout,
        stall_timeout_s=args.stall_timeout,
        image_period=args.image_period,
        cpu_threads=args.cpu_threads,
        namespace=args.namespace,
        realtime_priority=args.realtime_priority,
        composed=args.composed,
    )
    return int(run(config, log_dir=args.log_dir, summary_json=args.summary_json))
