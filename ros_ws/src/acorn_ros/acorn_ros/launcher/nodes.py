"""How to start the stack's nodes from this environment: executable, namespace, parameter files."""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

from acorn import topics


def package_config_dir() -> Path:
    """The acorn_ros package's config/ folder: the installed share/ (colcon) or the source tree."""
    if os.environ.get("AMENT_PREFIX_PATH"):  # a sourced colcon install space
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            installed = Path(get_package_share_directory("acorn_ros")) / "config"
            if installed.is_dir():
                return installed
        except (PackageNotFoundError, OSError):
            pass
    return Path(__file__).resolve().parents[2] / "config"


def node_executable(node: str) -> list[str]:
    """How to start ``node`` from this environment: its console script where pip put it (the
    venv's bin/, or lib/acorn_ros/ where ``ros2 run`` looks, as the package's setup.cfg asks for a
    develop install), else through the same entry point with ``python -m acorn_ros.entry``."""
    for script in (Path(sys.executable).parent / node, Path(sys.prefix) / "lib" / "acorn_ros" / node):
        if script.exists():
            return [str(script)]
    return [sys.executable, "-m", "acorn_ros.entry", node]


def command_with_parameters(node: str, params: dict[str, Any] | None = None, extra: list[str] | None = None) -> list[str]:
    """``node``'s command line (:func:`node_executable`) with ``-p name:=value`` overrides (booleans
    as ROS spells them) and ``extra`` arguments after."""
    arguments = ["--ros-args"]
    for name, value in (params or {}).items():
        text = ("true" if value else "false") if isinstance(value, bool) else str(value)
        arguments += ["-p", f"{name}:={text}"]
    return node_executable(node) + (arguments if len(arguments) > 1 else []) + list(extra or [])


def ros_arguments(parameter_files: list[Path], namespace: str) -> list[str]:
    """``--ros-args``: the namespace remap and the parameter files, in order."""
    arguments = ["--ros-args", "-r", f"__ns:={topics.normalize_namespace(namespace)}"]
    for path in parameter_files:
        arguments += ["--params-file", str(path)]
    return arguments


def node_command(node: str, parameter_files: list[Path], namespace: str = topics.NAMESPACE) -> list[str]:
    """Command line of one node with the run's parameter files, in ``namespace``."""
    return node_executable(node) + ros_arguments(parameter_files, namespace)


def node_parameter_files(node: str, overrides: Path) -> list[Path]:
    """The package default file of ``node`` (when it exists), then the run's overrides."""
    default = package_config_dir() / f"{node}.yaml"
    return [default, overrides] if default.is_file() else [overrides]


#: The name of the one process of a composed stack (its log is ``<name>.log``).
COMPOSED_PROCESS = "composed_stack"


def composed_command(nodes: list[str], parameter_files: list[Path], namespace: str = topics.NAMESPACE) -> list[str]:
    """Command line of one process holding ``nodes`` (:mod:`acorn_ros.composed`), in ``namespace``."""
    return [sys.executable, "-m", "acorn_ros.composed", *nodes, *ros_arguments(parameter_files, namespace)]
