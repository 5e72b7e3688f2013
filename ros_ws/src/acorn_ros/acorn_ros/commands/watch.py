"""``acorn watch``: a compact live view of the safety monitor (SAFETY and /diagnostics).

On a terminal, a panel of four lines that fits 80 columns is redrawn in place at each control step:
status, episode and step, AM-J / AM-E step terms and running means, the action jump, the policy's
latency and observation age, TDL as counts per joint group with the joints outside the band, and
the last WARN/ERROR. With ``--plain``, ``--once`` / ``--count`` or output to a file or pipe: one
line per step. A line whenever a /diagnostics status of the monitor changes level (e.g. to STALE
when the inputs stop). Uses the ROS domain of the environment (ROS_DOMAIN_ID).
"""

from __future__ import annotations

import argparse

from acorn import topics
from acorn.errors import ConfigError


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser("watch", help="live view of the safety monitor", description=__doc__)
    parser.add_argument("--once", action="store_true", help="print the first safety message and exit")
    parser.add_argument("--count", type=int, default=None, metavar="N", help="exit after N safety messages")
    parser.add_argument("--timeout", type=float, default=None, metavar="S",
                        help="give up (exit 1) if the messages have not come within S seconds")
    parser.add_argument("--namespace", default=topics.NAMESPACE,
                        help="the stack's ROS namespace (acorn run --namespace)")
    parser.add_argument("--topic", default=None,
                        help=f"live safety topic (default: the namespace's; {topics.SAFETY} in {topics.NAMESPACE})")
    parser.add_argument("--no-diagnostics", action="store_true", help="do not show /diagnostics changes")
    parser.add_argument("--plain", action="store_true", help="one line per step (for logs and pipes), not the panel")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    count = 1 if args.once else args.count
    if count is not None and count < 1:
        raise ConfigError(f"--count must be >= 1, got {count}")
    if args.timeout is not None and args.timeout <= 0:
        raise ConfigError(f"--timeout must be > 0 seconds, got {args.timeout}")
    from acorn_ros.tools.watch import watch

    return int(watch(args, count))
