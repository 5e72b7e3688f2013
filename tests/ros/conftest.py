"""Shared fixtures of the ROS tests: a free ROS domain per test, node processes, a probe node.

- ``ros_domain``: a ROS_DOMAIN_ID leased for this test only (``acorn_ros.launcher.domain``); the
  environment of started processes and the probe use it.
- ``ros_env``: the environment for node processes (stack defaults + the test's domain).
- ``start_node``: ``start_node("sim_bridge_node", params={...})`` starts a package executable as a
  real process (output to a log file under tmp_path), waits for it to log ``ready`` and stops it
  (SIGINT, escalating) at the end of the test; a node that never becomes ready fails the test
  with its log.
- ``probe``: a node in a fresh rclpy context in the test's domain, with helpers to subscribe,
  publish and spin until a condition holds (explicit timeouts, no retries).
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from acorn.launcher.processes import NodeProcess
from acorn_ros.launcher.domain import lease_domain
from ros_support import READY_TIMEOUT_S, ROS_WS, Probe, node_command, node_env, use_stack_profile_in_this_process

# Nodes and probes use the Fast DDS profile the launcher ships (see acorn_ros.launcher.transport).
use_stack_profile_in_this_process()


@pytest.fixture
def ros_domain() -> Iterator[int]:
    """A ROS domain id nobody else on this machine uses during the test."""
    lease = lease_domain()
    try:
        yield lease.domain_id
    finally:
        lease.release()


@pytest.fixture
def ros_env(ros_domain: int) -> dict[str, str]:
    """Environment of node processes: the stack defaults and the test's ROS domain."""
    return node_env(ros_domain)


@pytest.fixture
def start_node(ros_env: dict[str, str], tmp_path: Path) -> Iterator[Callable[..., NodeProcess]]:
    started: list[NodeProcess] = []

    def start(
        executable: str,
        params: dict[str, Any] | None = None,
        *,
        extra: list[str] | None = None,
        wait_ready: bool = True,
        env: dict[str, str] | None = None,
    ) -> NodeProcess:
        name = f"{executable}-{len(started)}"
        process = NodeProcess.start(
            name, node_command(executable, params, extra), env=env or ros_env, log_path=tmp_path / f"{name}.log"
        )
        started.append(process)
        if wait_ready and not process.wait_for_output("ready", READY_TIMEOUT_S):
            pytest.fail(f"{executable} did not become ready in {READY_TIMEOUT_S} s:\n{process.log_tail(40)}")
        return process

    yield start
    for process in started:
        code = process.stop(interrupt_timeout=10.0)
        # Shown by pytest only when the test fails.
        print(f"--- {process.name} (exit {code}) ---\n{process.log_tail(60)}")


@pytest.fixture
def make_probe(ros_domain: int) -> Iterator[Callable[[], Probe]]:
    """Creates probes on demand. Create a probe *after* starting the nodes it talks to: a DDS
    participant that already exists learns of a newer one only at its next periodic
    announcement (up to ~3 s with Fast DDS defaults), a new one discovers old ones at once."""
    probes: list[Probe] = []

    def make() -> Probe:
        probes.append(Probe(ros_domain))
        return probes[-1]

    yield make
    for instance in probes:
        instance.close()


@pytest.fixture
def probe(ros_domain: int) -> Iterator[Probe]:
    """A probe made at fixture setup (before the test starts nodes; see ``make_probe``)."""
    instance = Probe(ros_domain)
    try:
        yield instance
    finally:
        instance.close()


@pytest.fixture(scope="session")
def install_space(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A colcon build of ros_ws into a temp folder (nothing is written into the source tree), as
    ``make colcon`` does it: acorn_interfaces with CMake against the venv's ROS 2, then acorn_ros."""
    from acorn.ros_build import build_environment, cmake_args

    base = tmp_path_factory.mktemp("colcon")
    result = subprocess.run(
        [
            sys.executable, "-m", "colcon", "--log-base", str(base / "log"), "build",
            "--base-paths", str(ROS_WS / "src"), "--build-base", str(base / "build"),
            "--install-base", str(base / "install"), "--cmake-args", *cmake_args(),
        ],
        cwd=base, capture_output=True, text=True, timeout=600, check=False, env=build_environment(),
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    return base / "install"
