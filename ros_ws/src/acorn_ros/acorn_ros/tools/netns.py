"""Two "hosts" on one machine: two network namespaces joined by a veth pair (root only).

:func:`two_hosts` creates them (named with ``tag``), gives the ends ``10.231.0.1/24`` (the
robot's) and ``10.231.0.2/24`` (the policy's), brings both ends and each namespace's loopback up,
and removes both namespaces (and so the pair) on exit. Nothing outside them is addressed. A
command runs in one with :func:`in_namespace`. A tool for tests and benchmarks of the stack split
over hosts (docs/USING_ROS.md, "Across hosts"), not part of the stack.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass

from acorn.errors import AcornError


class NetnsError(AcornError, RuntimeError):
    """The namespaces cannot be made here (not root, no iproute2, or the kernel refuses)."""


@dataclass(frozen=True)
class Hosts:
    robot: str  # the robot's namespace
    policy: str  # the policy's namespace
    robot_address: str = "10.231.0.1"
    policy_address: str = "10.231.0.2"


def _ip(*args: str) -> None:
    result = subprocess.run(["ip", *args], capture_output=True, text=True)
    if result.returncode != 0:
        raise NetnsError(f"ip {' '.join(args)}: {result.stderr.strip()}")


def can_make_namespaces() -> str | None:
    """Why :func:`two_hosts` cannot work here, or None."""
    if os.geteuid() != 0:
        return "network namespaces need root"
    if shutil.which("ip") is None:
        return "network namespaces need iproute2's ip (apt-get install iproute2)"
    return None


@contextmanager
def two_hosts(tag: str) -> Iterator[Hosts]:
    """See the module docstring. Raises NetnsError when they cannot be made."""
    why = can_make_namespaces()
    if why:
        raise NetnsError(why)
    hosts = Hosts(f"acorn_robot_{tag}", f"acorn_policy_{tag}")
    robot_end, policy_end = f"ar{tag}"[:15], f"ap{tag}"[:15]
    made: list[str] = []
    try:
        for namespace in (hosts.robot, hosts.policy):
            _ip("netns", "add", namespace)
            made.append(namespace)
        _ip("link", "add", robot_end, "type", "veth", "peer", "name", policy_end)
        _ip("link", "set", robot_end, "netns", hosts.robot)
        _ip("link", "set", policy_end, "netns", hosts.policy)
        for namespace, device, address in ((hosts.robot, robot_end, hosts.robot_address),
                                           (hosts.policy, policy_end, hosts.policy_address)):
            _ip("-n", namespace, "addr", "add", f"{address}/24", "dev", device)
            _ip("-n", namespace, "link", "set", device, "up")
            _ip("-n", namespace, "link", "set", "lo", "up")
        yield hosts
    finally:
        for namespace in made:
            subprocess.run(["ip", "netns", "del", namespace], capture_output=True)


def in_namespace(namespace: str, command: Sequence[str]) -> list[str]:
    """``command`` run inside ``namespace``."""
    return ["ip", "netns", "exec", namespace, *command]
