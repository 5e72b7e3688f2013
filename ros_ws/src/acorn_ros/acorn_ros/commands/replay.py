"""``acorn replay BAG``: republish a recorded bag on live topics with its original timing."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from acorn.errors import ConfigError


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "replay", help="republish a bag's messages (and /clock) on live ROS 2 topics with their timing"
    )
    parser.add_argument("bag", type=Path,
                        help="bag directory or .mcap file, or a folder holding exactly one bag at any depth")
    parser.add_argument("--rate", type=float, default=1.0, help="playback speed factor (default 1.0)")
    parser.add_argument("--loop", action="store_true", help="replay again and again until Ctrl-C")
    parser.add_argument("--topics", nargs="+", metavar="TOPIC", help="replay only these topics (default: all)")
    parser.add_argument("--no-clock", action="store_true", help="do not publish /clock")
    parser.add_argument("--wait-for-subscribers", type=int, default=0, metavar="N",
                        help="before playing, wait until every topic has N subscribers (default 0)")
    parser.add_argument("--wait-timeout", type=float, default=10.0,
                        help="give up waiting for subscribers after this many seconds (default 10)")
    parser.add_argument("--delay", type=float, default=0.5,
                        help="seconds between creating the publishers and the first message, for "
                             "discovery (default 0.5)")
    parser.set_defaults(func=run)


def _one_bag(path: Path) -> Path:
    from acorn.bag.discovery import find_bags

    bags = find_bags([path])
    if len(bags) > 1:
        shown = ", ".join(str(b) for b in bags[:3]) + (", ..." if len(bags) > 3 else "")
        raise ConfigError(f"{path} holds {len(bags)} bags ({shown}); acorn replay plays one: give one of them")
    if bags[0] != path:
        print(f"acorn replay: found 1 bag in {path}: {bags[0]}", file=sys.stderr)
    return bags[0]


def run(args: argparse.Namespace) -> int:
    if not args.rate > 0:
        raise ConfigError(f"--rate must be > 0, got {args.rate}")
    if args.wait_for_subscribers < 0 or args.delay < 0 or args.wait_timeout <= 0:
        raise ConfigError("--wait-for-subscribers and --delay must be >= 0, --wait-timeout > 0")

    from acorn_ros.tools.replay import replay

    return int(replay(args, _one_bag(args.bag)))
