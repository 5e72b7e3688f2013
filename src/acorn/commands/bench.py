"""``acorn bench TARGET``: benchmarks that print ratios measured in one run."""

from __future__ import annotations

import argparse
import importlib

from acorn.commands import BENCH_GROUP, plugins

# target -> module offering add_arguments(parser) and run(args) -> int; the targets that start the
# ROS stack are added by the ROS package (entry-point group BENCH_GROUP), listed where it is installed
TARGETS: dict[str, str] = {
    "sim": "acorn.bench.sim",
    "policy": "acorn.bench.policy",
    "monitor": "acorn.bench.monitor",
}


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    modules = dict(TARGETS)
    modules.update({name: point.value for name, point in plugins(BENCH_GROUP).items() if name not in modules})
    parser = subparsers.add_parser("bench", help=f"run a benchmark ({', '.join(modules)})")
    targets = parser.add_subparsers(dest="target", metavar="TARGET", required=True)
    for name, module_name in modules.items():
        module = importlib.import_module(module_name)
        target_parser = targets.add_parser(name, help=(module.__doc__ or "").strip().splitlines()[0])
        module.add_arguments(target_parser)
        target_parser.set_defaults(func=module.run)
