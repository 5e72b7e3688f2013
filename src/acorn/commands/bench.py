"""``acorn bench TARGET``: benchmarks that print ratios measured in one run."""

from __future__ import annotations

import argparse
import importlib

from acorn.commands import ROS_MODULES

# target -> module offering add_arguments(parser) and run(args) -> int; the two that run the ROS
# stack are on the ROS side (listed only where acorn_ros is installed)
TARGETS: dict[str, str] = {
    "sim": "acorn.bench.sim",
    "policy": "acorn.bench.policy",
    "stack": "acorn_ros.bench.stack",
    "monitor": "acorn.bench.monitor",
    "realtime": "acorn_ros.bench.realtime",
}


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser("bench", help="run a benchmark (sim, policy, stack, monitor, realtime)")
    targets = parser.add_subparsers(dest="target", metavar="TARGET", required=True)
    for name, module_name in TARGETS.items():
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as error:
            if error.name != module_name and (error.name or "").split(".")[0] not in ROS_MODULES:
                raise
            continue
        target_parser = targets.add_parser(name, help=(module.__doc__ or "").strip().splitlines()[0])
        module.add_arguments(target_parser)
        target_parser.set_defaults(func=module.run)
