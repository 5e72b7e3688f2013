"""The nodes' console entry points (what ``ros2 run acorn_ros <node>`` starts).

Each applies the stack's environment defaults (:mod:`acorn.environment`: ``MUJOCO_GL=egl``, the
RMW, localhost discovery, the Fast DDS profile; values already set are kept) and only then
imports its node module: MuJoCo reads ``MUJOCO_GL`` when it is imported, and the node modules
import it at their top, so a node started bare on a headless machine would otherwise render
through GLFW and die at its first reset.
"""

from __future__ import annotations

import importlib
import sys

from acorn.environment import apply_defaults


def _start(module: str) -> int:
    apply_defaults()
    main = importlib.import_module(f"acorn_ros.{module}").main
    return int(main())


def sim_bridge_node() -> int:
    return _start("sim_bridge_node")


def acorn_policy_node() -> int:
    return _start("acorn_policy_node")


def noise_injector_node() -> int:
    return _start("noise_injector_node")


def safety_monitor_node() -> int:
    return _start("safety_monitor_node")


NODES = (sim_bridge_node, acorn_policy_node, noise_injector_node, safety_monitor_node)

if __name__ == "__main__":  # python -m acorn_ros.entry <node> [ROS arguments]
    names = [entry.__name__ for entry in NODES]
    node = sys.argv.pop(1) if len(sys.argv) > 1 else ""
    if node not in names:
        sys.exit(f"usage: python -m acorn_ros.entry NODE [--ros-args ...]; NODE is one of {', '.join(names)} (got {node!r})")
    raise SystemExit(_start(node))
