"""``python -m acorn_ros.tools.parameter_files [--check]``: each node's package parameter file,
``config/<node>.yaml``, written from its parameter table (the stage module's ``PARAMETERS``, the
one definition of every default, its help and its check).

The files are what ``ros2 run acorn_ros <node> --ros-args --params-file`` and the launcher (first,
before a run's overrides) read; generated, so a default changed in the table changes the file
when this is run, and ``--check`` (a test runs it) fails while a file is out of date.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import textwrap
from pathlib import Path

import yaml

from acorn.deploy.parameters import ParameterSpec
from acorn.launcher.config import NODES

#: The module whose ``PARAMETERS`` each node declares.
NODE_TABLES: dict[str, str] = {
    "sim_bridge_node": "acorn.deploy.sim_stage",
    "acorn_policy_node": "acorn.deploy.policy_stage",
    "noise_injector_node": "acorn.deploy.noise_stage",
    "safety_monitor_node": "acorn.deploy.monitor_config",
}
assert set(NODE_TABLES) == set(NODES)
#: The package's config/ folder in the source tree.
CONFIG_DIR = Path(__file__).resolve().parents[2] / "config"


def _scalar(value: object) -> str:
    text = yaml.safe_dump(value, default_flow_style=True, width=10**6)
    return text.removesuffix("\n...\n").strip()


def parameter_file(node: str, specs: tuple[ParameterSpec, ...]) -> str:
    """The YAML text of ``node``'s parameter file: every parameter with its default, its help above it."""
    table = NODE_TABLES[node]
    lines = [
        f"# Parameters of {node} (ros2 run acorn_ros {node} --ros-args --params-file <this>), with their defaults.",
        f"# Generated from {table}.PARAMETERS by `python -m acorn_ros.tools.parameter_files`: edit the table, not this.",
        "# The launcher (`acorn run`) passes this file first, then its own overrides.",
        f"/**/{node}:",
        "  ros__parameters:",
    ]
    for spec in specs:
        access = "" if spec.read_only else " (may be set while the node runs: ros2 param set)"
        lines += textwrap.wrap(spec.description + access, width=96, initial_indent="    # ", subsequent_indent="    # ")
        lines.append(f"    {spec.name}: {_scalar(spec.default)}")
    return "\n".join(lines) + "\n"


def expected_files() -> dict[Path, str]:
    """Each node's parameter file path and the text it should hold."""
    return {CONFIG_DIR / f"{node}.yaml": parameter_file(node, importlib.import_module(module).PARAMETERS)
            for node, module in NODE_TABLES.items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m acorn_ros.tools.parameter_files", description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 naming each file that is out of date")
    args = parser.parse_args(argv)
    stale = {path: text for path, text in expected_files().items() if not path.is_file() or path.read_text() != text}
    if args.check:
        for path in stale:
            print(f"{path} is out of date: run python -m acorn_ros.tools.parameter_files", file=sys.stderr)
        return 1 if stale else 0
    for path, text in stale.items():
        path.write_text(text)
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
