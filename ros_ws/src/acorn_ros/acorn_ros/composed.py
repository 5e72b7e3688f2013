"""The stack's nodes composed: one process, one executor, each still its own node.

``python -m acorn_ros.composed NODE [NODE ...] --ros-args ...`` builds the named nodes (in the
order given) in one rclpy context and spins them with one single-threaded executor, as ROS 2's
manual composition does: every node keeps its name, namespace, parameters (a parameters file's
``/**/<node>`` section reaches only that node), topics and services, and the graph and bags are
those of separate processes. A message for a node of the same process is handed over in the
process (:mod:`acorn_ros.intra_process`); every message still goes through the middleware to the
other processes (the monitor's bag, the launcher, the ROS 2 CLI). Lockstep only: in real time the sim's tick
runs under its own SCHED_FIFO priority and the policy infers in a worker thread, which one
interpreter would serialise. On SIGINT/SIGTERM what is queued is drained first when the monitor
is among the nodes (it finalises its bag).
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Sequence

from acorn.environment import apply_defaults
from acorn.errors import ConfigError
from acorn.launcher.config import MONITOR_NODE, NODES
from acorn_ros import intra_process
from acorn_ros.runtime import EXIT_CONFIG_ERROR, run_nodes

#: Module and class of each node.
NODE_CLASSES: dict[str, tuple[str, str]] = {
    "sim_bridge_node": ("acorn_ros.sim_bridge_node", "SimBridgeNode"),
    "acorn_policy_node": ("acorn_ros.acorn_policy_node", "AcornPolicyNode"),
    "noise_injector_node": ("acorn_ros.noise_injector_node", "NoiseInjectorNode"),
    "safety_monitor_node": ("acorn_ros.safety_monitor_node", "SafetyMonitorNode"),
}
assert set(NODE_CLASSES) == set(NODES)


def _factory(name: str) -> Callable[[], object]:
    def build() -> object:
        module, cls = NODE_CLASSES[name]
        return getattr(importlib.import_module(module), cls)()  # imported after apply_defaults (MUJOCO_GL)

    return build


def main(args: Sequence[str] | None = None) -> int:
    apply_defaults()  # before any node module imports MuJoCo
    argv = list(sys.argv if args is None else args)
    split = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    names, ros_args = argv[1:split], [argv[0], *argv[split:]]
    unknown = [name for name in names if name not in NODE_CLASSES]
    if not names or unknown:
        print(f"error: usage: python -m acorn_ros.composed NODE [NODE ...] [--ros-args ...]; NODE is one of "
              f"{', '.join(NODE_CLASSES)} (got {', '.join(unknown) or 'none'})", file=sys.stderr, flush=True)
        return EXIT_CONFIG_ERROR
    if len(set(names)) < len(names):
        print(f"error: a node is named twice: {' '.join(names)}", file=sys.stderr, flush=True)
        return EXIT_CONFIG_ERROR
    from acorn_ros.safety_monitor_node import DRAIN_S

    drain_s = DRAIN_S if MONITOR_NODE in names else None
    try:
        intra_process.enable()  # before run_nodes' rclpy.init creates the participant
    except ConfigError as error:
        print(f"error: {error}", file=sys.stderr, flush=True)
        return EXIT_CONFIG_ERROR
    return run_nodes([_factory(name) for name in names], ros_args, drain_s=drain_s)


if __name__ == "__main__":
    raise SystemExit(main())
