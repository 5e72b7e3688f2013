"""The process environment every command of the stack needs, defined in this one place.

``python -m acorn.environment`` prints ``export`` lines for shells (the Makefile and the Docker
image evaluate them); Python entry points call :func:`apply_defaults` before importing rclpy or
mujoco. A variable already set by the user is never overridden.
"""

from __future__ import annotations

import os
import shlex
import sys
from collections.abc import MutableMapping
from pathlib import Path

#: Fast DDS profile with a shared-memory segment large enough for 480x640 frames (measured in
#: the ROS package's transport benchmark: defaults lost about half of them, this profile none).
FASTDDS_PROFILE = Path(__file__).resolve().parent / "launcher" / "fastdds_profile.xml"

#: Fast DDS profile for a stack split over hosts: UDPv4 on every interface, no shared memory
#: (:func:`across_hosts` sets it; docs/USING_ROS.md says what a user sets).
HOSTS_FASTDDS_PROFILE = Path(__file__).resolve().parent / "launcher" / "fastdds_hosts.xml"

DEFAULTS: dict[str, str] = {
    # Headless MuJoCo rendering through EGL (Mesa llvmpipe on CPU machines).
    "MUJOCO_GL": "egl",
    # PyOpenGL must pick the same platform as MuJoCo.
    "PYOPENGL_PLATFORM": "egl",
    "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
    # Keep DDS discovery on this machine: tests and sweeps must never reach the network.
    "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
    "FASTRTPS_DEFAULT_PROFILES_FILE": str(FASTDDS_PROFILE),
    # The ROS 2 wheels lay this venv out as a ROS prefix (share/<package>, the ament index), and
    # make setup installs acorn_interfaces there: the ROS 2 CLI (ros2 interface, topic echo)
    # finds packages through it without anything sourced.
    "AMENT_PREFIX_PATH": sys.prefix,
}


def across_hosts(environ: MutableMapping[str, str], peers: tuple[str, ...] = ()) -> MutableMapping[str, str]:
    """``environ`` made to discover nodes on other hosts: the hosts profile, and discovery by
    multicast on the local network (``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET``), or with ``peers``
    (the other hosts' addresses) unicast to them (``ROS_STATIC_PEERS``). Overrides what is set."""
    environ["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(HOSTS_FASTDDS_PROFILE)
    if peers:
        environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        environ["ROS_STATIC_PEERS"] = ";".join(peers)
    else:
        environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"
        environ.pop("ROS_STATIC_PEERS", None)
    return environ


def apply_defaults(environ: MutableMapping[str, str] | None = None) -> None:
    """Set every default that is not already set in ``environ`` (``os.environ`` by default)."""
    target = os.environ if environ is None else environ
    for name, value in DEFAULTS.items():
        target.setdefault(name, value)


def export_lines() -> str:
    """Shell ``export`` lines that set the defaults unless already set."""
    return "\n".join(
        f"export {name}=${{{name}:-{shlex.quote(value)}}}" for name, value in DEFAULTS.items()
    )


if __name__ == "__main__":
    sys.stdout.write(export_lines() + "\n")
