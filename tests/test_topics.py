"""Topic names in a namespace: what the nodes create, what bags hold, how readers map them back."""

from __future__ import annotations

import pytest

from acorn import topics
from acorn.errors import ConfigError
from acorn.launcher.config import RunConfig
from acorn.launcher.launch_arguments import run_config_from_launch


def test_the_stacks_topics_are_created_relative_to_the_nodes_namespace() -> None:
    assert topics.relative(topics.JOINT_STATES) == "joint_states"
    assert topics.relative(topics.RESET_SERVICE) == "sim/reset"
    assert topics.relative(topics.CLOCK) == "clock"  # each stack's sim has its own time
    assert topics.relative(topics.DIAGNOSTICS) == "/diagnostics"  # ROS's aggregator topic stays global


@pytest.mark.parametrize(("namespace", "expected"), [
    ("r1", "/r1/joint_states"), ("/r1", "/r1/joint_states"), ("/r1/", "/r1/joint_states"),
    ("robots/left", "/robots/left/joint_states"), ("/", "/joint_states"), ("/acorn", topics.JOINT_STATES),
])
def test_a_topic_in_a_namespace(namespace: str, expected: str) -> None:
    assert topics.in_namespace(topics.JOINT_STATES, namespace) == expected
    assert topics.in_namespace(topics.DIAGNOSTICS, namespace) == "/diagnostics"


@pytest.mark.parametrize("namespace", ["1robot", "r-1", "r 1", "a//b", "r1?"])
def test_a_name_that_is_no_ros_namespace_is_refused_saying_what_a_namespace_is(namespace: str) -> None:
    with pytest.raises(ConfigError, match="is not a ROS 2 namespace"):
        topics.normalize_namespace(namespace)
    with pytest.raises(ConfigError, match="is not a ROS 2 namespace"):
        RunConfig(namespace=namespace)


def test_the_namespace_of_a_bag_is_found_from_its_sim_step_topic() -> None:
    assert topics.namespace_of(["/r2/joint_states", "/r2/sim/step", "/diagnostics"]) == "/r2"
    assert topics.namespace_of(["/sim/step"]) == "/"
    assert topics.namespace_of([topics.SIM_STEP, "/clock"]) == topics.NAMESPACE
    assert topics.namespace_of(["/joint_states"]) == topics.NAMESPACE  # no stack: the default


def test_acorn_run_and_the_launch_file_put_every_node_in_the_runs_namespace() -> None:
    assert RunConfig().namespace == "/acorn"
    assert run_config_from_launch({"namespace": "r1"}) == RunConfig(namespace="/r1")
    from acorn_ros.launcher.nodes import node_command  # the ROS side: how a node is started

    command = node_command("sim_bridge_node", [], "r1")
    assert command[command.index("--ros-args"):][:3] == ["--ros-args", "-r", "__ns:=/r1"]


def test_a_stacks_diagnostics_names_carry_its_namespace() -> None:
    assert [topics.diagnostics_name(ns) for ns in ("/acorn", "r1", "/robots/left", "/")] == [
        "acorn", "r1", "robots/left", "acorn"]
