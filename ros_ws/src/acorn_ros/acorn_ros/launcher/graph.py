"""What the launcher looks for in the ROS graph: the stack's nodes and the control loop's endpoints,
and whether another stack already publishes in a namespace."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from acorn import topics
from acorn.launcher.config import NOISE_NODE, POLICY_NODE, SIM_NODE

#: (topic, node that must publish it, node that must subscribe to it) for the control loop, per
#: mode: lockstep sends one action per step, real time streams plans to the sim.
LOOP_ENDPOINTS: dict[str, tuple[tuple[str, str, str], ...]] = {
    "lockstep": (
        (topics.CAMERA_IMAGE, SIM_NODE, POLICY_NODE),
        (topics.JOINT_STATES, SIM_NODE, POLICY_NODE),
        (topics.POLICY_ACTION, POLICY_NODE, NOISE_NODE),
        (topics.COMMAND, NOISE_NODE, SIM_NODE),
        (topics.SIM_STEP, SIM_NODE, NOISE_NODE),
    ),
    "realtime": (
        (topics.CAMERA_IMAGE, SIM_NODE, POLICY_NODE),
        (topics.JOINT_STATES, SIM_NODE, POLICY_NODE),
        (topics.POLICY_TRAJECTORY, POLICY_NODE, NOISE_NODE),
        (topics.COMMAND_TRAJECTORY, NOISE_NODE, SIM_NODE),
        (topics.SIM_STEP, SIM_NODE, NOISE_NODE),
    ),
}


def missing_in_graph(node: Any, namespace: str, nodes: Sequence[str], mode: str) -> list[str]:
    """What ``node`` (any node in the stack's domain) does not yet see of the stack in ``namespace``:
    each of ``nodes``, and each loop topic's publisher and subscriber of ``mode``."""
    names = {name for name, node_namespace in node.get_node_names_and_namespaces() if node_namespace == namespace}
    missing = [f"node {namespace.rstrip('/')}/{name}" for name in nodes if name not in names]
    for canonical, publisher, subscriber in LOOP_ENDPOINTS[mode]:
        topic = topics.in_namespace(canonical, namespace)
        publishers = {info.node_name for info in node.get_publishers_info_by_topic(topic)}
        subscribers = {info.node_name for info in node.get_subscriptions_info_by_topic(topic)}
        if publisher not in publishers:
            missing.append(f"{publisher} publishing {topic}")
        if subscriber not in subscribers:
            missing.append(f"{subscriber} subscribing to {topic}")
    return missing


def stack_publisher(node: Any, namespace: str) -> tuple[str, str] | None:
    """(node, topic) of a node that publishes a stack's sim step, episode events or commands in
    ``namespace`` (the first by name), or None."""
    watched = [topics.in_namespace(name, namespace) for name in (topics.SIM_STEP, topics.EPISODE_EVENTS, topics.COMMAND)]
    found = {(info.node_namespace.rstrip("/") + "/" + info.node_name, topic)
             for topic in watched for info in node.get_publishers_info_by_topic(topic)}
    return sorted(found)[0] if found else None
