"""``acorn bench TARGET``: benchmarks that print ratios measured in one run."""

from __future__ import annotations

import argparse
import importlib

# target -> module under acorn.bench offering add_arguments(parser) and run(args) -> int
TARGETS: dict[str, str] = {
    "sim": "sim",
    "policy": "policy",
    "stack": "stack",
    "monitor": "monitor",
    "realtime": "realtime",
}


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("bench", help="run a benchmark (sim, policy, stack, monitor, realtime)")
    targets = parser.add_subparsers(dest="target", metavar="TARGET", required=True)
    for name, module_name in TARGETS.items():
        try:
            module = importlib.import_module(f"acorn.bench.{module_name}")
        except ModuleNotFoundError as error:
            if error.name != f"acorn.bench.{module_name}":
                raise
            continue
        target_parser = targets.add_parser(name, help=(module.__doc__ or "").strip().splitlines()[0])
        module.add_arguments(target_parser)
        target_parser.set_defaults(func=module.run)
