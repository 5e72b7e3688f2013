"""Sub-commands of the ``acorn`` CLI, one module each (see :mod:`acorn.cli`).

The core never imports ROS. The commands that run on ROS 2 (``run``, ``eval``, ``replay``,
``watch``, ``foxglove``; ``bench`` targets that start the stack) come from the ROS package of
this repository, which adds them through the Python entry-point groups :data:`COMMAND_GROUP` and
:data:`BENCH_GROUP` (the way ros2cli finds its verbs): each entry point names a module offering
``add_parser(subparsers)`` (a command) or ``add_arguments(parser)`` and ``run(args)`` (a bench
target).
"""

from __future__ import annotations

from importlib.metadata import EntryPoint, entry_points

#: Entry-point group of commands added by other packages (name = module with ``add_parser``).
COMMAND_GROUP = "acorn.commands"
#: Entry-point group of ``acorn bench`` targets added by other packages.
BENCH_GROUP = "acorn.bench"
#: The commands the ROS package adds: what ``acorn --help`` lists as missing when it is not installed.
ROS_COMMANDS = ("run", "eval", "replay", "watch", "foxglove")
#: How to get them.
INSTALL_ROS_SIDE = ("install the ROS package of this repository: `make setup` does it (with ROS 2 Jazzy's rclpy "
                    "and messages from PyPI), or `pip install -e` its folder under ros_ws/src/ into an environment "
                    "that has ROS 2")


def plugins(group: str) -> dict[str, EntryPoint]:
    """The entry points of ``group`` by name (the first installed one of a name wins)."""
    found: dict[str, EntryPoint] = {}
    for point in entry_points(group=group):
        found.setdefault(point.name, point)
    return found
