"""A SIGKILLed Fast DDS participant's shared-memory files are removed; a live one's stay and work.

Real participants (rclpy nodes with the stack's Fast DDS profile) in the test's own domain: one is
killed, one lives. Cleaning the domain removes exactly the dead one's segment and ports, and a
new participant still discovers the live one.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Iterable

import pytest

from acorn_ros.launcher import shm

pytestmark = pytest.mark.ros

NODE = textwrap.dedent("""
    import sys, time, rclpy
    from rclpy.node import Node
    rclpy.init()
    node = Node(sys.argv[1])
    if sys.argv[2] == "live":
        print("ready", flush=True)
        while True:
            rclpy.spin_once(node, timeout_sec=0.1)
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and sys.argv[2] not in node.get_node_names():
        rclpy.spin_once(node, timeout_sec=0.1)
    print("found" if sys.argv[2] in node.get_node_names() else f"not found: {node.get_node_names()}", flush=True)
""")


def start(env: dict[str, str], name: str, mode: str) -> subprocess.Popen[str]:
    process = subprocess.Popen([sys.executable, "-c", NODE, name, mode], env=env, stdout=subprocess.PIPE, text=True)
    assert process.stdout is not None
    assert process.stdout.readline().strip() == "ready", f"{name} did not start"
    return process


def files() -> set[str]:
    return set(os.listdir(shm.SHM_DIR))


def _locks() -> list[tuple[int, int]]:
    """(pid, inode) of every lock on this machine (/proc/locks: "1: FLOCK ADVISORY WRITE PID MAJ:MIN:INODE ...")."""
    found = []
    with open("/proc/locks") as locks:
        for line in locks:
            fields = line.replace(" -> ", " ").split()
            if len(fields) > 5:
                found.append((int(fields[4]), int(fields[5].rsplit(":", 1)[1])))
    return found


def locked_by(pid: int) -> set[str]:
    """The lock files (``..._el``, ``..._sl``) in /dev/shm that process ``pid`` holds a lock on."""
    inodes = {inode for holder, inode in _locks() if holder == pid}
    names = set()
    for name in files():
        if name.endswith(("_el", "_sl")):
            try:
                if os.stat(shm.SHM_DIR / name).st_ino in inodes:
                    names.add(name)
            except FileNotFoundError:
                continue
    return names


def family(lock_files: Iterable[str]) -> set[str]:
    """Those lock files with what they guard: the file itself, its other lock, a port's semaphore."""
    names = set()
    for lock in lock_files:
        base = lock[:-3]
        names |= {base, f"{base}_el", f"{base}_sl", f"sem.{base}_mutex"}
    return names


def present(base: str) -> bool:
    """Whether a file of ``base`` (itself or its lock files) is still in /dev/shm."""
    return any((shm.SHM_DIR / f"{base}{suffix}").exists() for suffix in ("", "_el", "_sl"))


def holders(base: str) -> list[tuple[int, str]]:
    """(pid, command line) of each process holding a lock on ``base``'s lock files."""
    inodes = set()
    for suffix in ("_el", "_sl"):
        try:
            inodes.add(os.stat(shm.SHM_DIR / f"{base}{suffix}").st_ino)
        except FileNotFoundError:
            continue
    found = []
    for pid, inode in _locks():
        if inode in inodes:
            try:
                command = open(f"/proc/{pid}/cmdline", "rb").read().replace(b"\0", b" ").decode(errors="replace")
            except OSError:
                command = "?"
            found.append((pid, command[:200]))
    return found


@pytest.mark.skipif(not shm.SHM_DIR.is_dir(), reason="Fast DDS keeps shared memory in /dev/shm on Linux only")
def test_a_killed_participants_files_go_and_a_live_one_keeps_talking(
    ros_env: dict[str, str], ros_domain: int
) -> None:
    before = files()
    live = start(ros_env, "zombie_test_live", "live")
    try:
        dead = start(ros_env, "zombie_test_dead", "live")
        # Its files are the ones it locks: Fast DDS reuses a port's file that an earlier participant
        # left, so they need not be new. Its port may come a moment after it says ready (seen under load).
        deadline = time.monotonic() + 15.0
        while True:
            locked = {name[:-3] for name in locked_by(dead.pid)}
            live_files = family(locked_by(live.pid))
            if any(name.startswith("fastrtps_port") for name in locked) or time.monotonic() > deadline:
                break
            time.sleep(0.2)
        ports = range(7400 + 250 * ros_domain, 7400 + 250 * (ros_domain + 1))  # the domain's RTPS ports
        assert any(int(name[len("fastrtps_port"):]) in ports for name in locked if name.startswith("fastrtps_port")), locked
        assert any(not name.startswith("fastrtps_port") for name in locked), locked  # a segment
        locked = {name for name in locked if not name.startswith("fastrtps_port") or int(name[len("fastrtps_port"):]) in ports}
        dead_files = family(f"{base}{suffix}" for base in locked for suffix in ("_el", "_sl"))
        dead.send_signal(signal.SIGKILL)
        dead.wait(10)
        assert any(present(base) for base in locked), "Fast DDS removed a killed participant's files at once"

        # The live participant's Fast DDS removes a dead one's files too, seconds later (seen here
        # with no cleaning of ours: its port and a segment gone within 10 s; that it holds the
        # lock while it checks, so that ours skips them, is our guess): what counts is that they go.
        removed: set[str] = set()
        deadline = time.monotonic() + 40.0
        while True:
            removed |= {path.name for path in shm.remove_zombies(ros_domain, min_age_s=0.0)}
            if not any(present(base) for base in locked) or time.monotonic() > deadline:
                break
            time.sleep(0.5)
        assert removed, f"nothing removed of {sorted(dead_files)}"
        assert removed <= dead_files | before, f"removed a file made since by the live participant: {removed - dead_files - before}"
        assert not removed & live_files, "removed a file of the live participant"
        # What is left must be in use: its lock held by a live process (named, should one be).
        held = {base: holders(base) for base in sorted(locked) if present(base)}
        assert all(held.values()), f"dead files left that nobody holds: {held}"
        if held:  # in use by a live process: correctly left; said, so a log shows who
            print(f"left, in use: {held}")

        finder = subprocess.run([sys.executable, "-c", NODE, "zombie_test_finder", "zombie_test_live"], env=ros_env,
                                capture_output=True, text=True, timeout=60)
        assert finder.stdout.strip() == "found", finder.stdout + finder.stderr
    finally:
        live.kill()
        live.wait(10)
