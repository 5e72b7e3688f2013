"""Helpers of the ROS tests (imported by conftest.py and the test modules as ``ros_support``)."""

from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from acorn.launcher.config import node_process_env, with_stack_profile
from acorn_ros.launcher.nodes import command_with_parameters as node_command  # noqa: F401  (the tests import it from here)

#: How long a started node may take to log ``ready`` [s].
READY_TIMEOUT_S = 20.0
#: How long a new service client waits after ``service_is_ready`` before its first request [s].
NEW_CLIENT_SETTLE_S = 0.5


class Probe:
    """A test-side node in its own rclpy context; callbacks run only inside :meth:`spin_until`."""

    def __init__(self, domain_id: int, *, executor_type: type | None = None) -> None:
        """``executor_type``: rclpy's ``SingleThreadedExecutor`` unless given (an Executor class)."""
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor

        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node("test_probe", context=self.context)
        self.executor = (executor_type or SingleThreadedExecutor)(context=self.context)
        self.executor.add_node(self.node)
        self._lock = threading.Lock()
        self._clients: dict[str, Any] = {}

    def collect(self, message_type: type, topic: str, qos: Any) -> list[Any]:
        """Subscribe to ``topic``; received messages are appended to the returned list."""
        received: list[Any] = []
        self.node.create_subscription(message_type, topic, received.append, qos)
        return received

    def spin_until(self, condition: Callable[[], bool], timeout: float) -> bool:
        """Process callbacks until ``condition()`` holds; False after ``timeout`` seconds."""
        deadline = time.monotonic() + timeout
        while not condition():
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return False
            self.executor.spin_once(timeout_sec=min(0.05, remaining))
        return True

    def spin_for(self, seconds: float) -> None:
        """Process callbacks for ``seconds``."""
        self.spin_until(lambda: False, seconds)

    def call(self, service_type: type, name: str, request: Any, timeout: float) -> Any:
        """Call a service and return its response (fails the test on timeout).

        One client per service, kept for the probe's life, and a new client's first request waits
        :data:`NEW_CLIENT_SETTLE_S` after the service is ready: ``service_is_ready`` says the
        client has matched the server, not that the server has matched the client's response
        reader, and a response sent before that is lost (ros2/rmw_fastrtps#418, #467; a reset here
        went unanswered for 15 s in a loaded CI run once each test made a fresh client per call)."""
        client = self._clients.get(name)
        if client is None:
            client = self._clients[name] = self.node.create_client(service_type, name)
            if not self.spin_until(client.service_is_ready, timeout):
                pytest.fail(f"service {name} not available within {timeout} s")
            self.spin_for(NEW_CLIENT_SETTLE_S)
        elif not self.spin_until(client.service_is_ready, timeout):
            pytest.fail(f"service {name} not available within {timeout} s")
        future = client.call_async(request)
        if not self.spin_until(future.done, timeout):
            pytest.fail(f"service {name} did not answer within {timeout} s")
        return future.result()

    def start_run(self, service: str, request: Any, timeout: float) -> Any:
        """``service`` (a policy node's ``~/start_run``) called until it stops refusing for want of a
        first joint state or camera frame: the node's subscription may match the robot's publisher
        later than the probe's does (seen in a loaded CI run); any other refusal is returned at once."""
        from acorn_interfaces.srv import Reset

        deadline = time.monotonic() + timeout
        while True:
            response = self.call(Reset, service, request, timeout)
            if response.success or not response.message.endswith("received yet") or time.monotonic() > deadline:
                return response
            self.spin_for(0.2)

    def wait_for_subscribers(self, publisher: Any, count: int, timeout: float) -> None:
        if not self.spin_until(lambda: publisher.get_subscription_count() >= count, timeout):
            pytest.fail(f"{publisher.topic_name}: no subscriber matched within {timeout} s")

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def node_env(domain_id: int) -> dict[str, str]:
    """Environment of node processes: this process's, the stack defaults, the given ROS domain."""
    return node_process_env(dict(os.environ), domain_id)


def use_stack_profile_in_this_process() -> None:
    """Make this process's DDS participants (probes) use the launcher's Fast DDS profile."""
    os.environ.update(with_stack_profile(dict(os.environ)))


ROS_WS = Path(__file__).resolve().parents[2] / "ros_ws"
PACKAGE = "acorn_ros"


def ros2_run_environment(install: Path, base: dict[str, str]) -> dict[str, str]:
    """``base`` after what the README tells a ROS user to do: source the install space's
    ``setup.sh``, then put the venv on AMENT_PREFIX_PATH (where the pip-installed ROS 2 CLI
    registers its packages; sourcing does not add it)."""
    import subprocess

    dump = subprocess.run(
        ["bash", "-c", f'source "{install / "setup.sh"}" && env -0'],
        env=base, capture_output=True, check=True, timeout=60,
    ).stdout.decode()
    env = dict(item.split("=", 1) for item in dump.split("\0") if "=" in item)
    assert str(install / PACKAGE) in env.get("AMENT_PREFIX_PATH", ""), "sourcing setup.sh did not set AMENT_PREFIX_PATH"
    env["AMENT_PREFIX_PATH"] = os.pathsep.join([env["AMENT_PREFIX_PATH"], sys.prefix])
    return env
