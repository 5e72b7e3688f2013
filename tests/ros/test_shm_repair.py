"""The shipped Fast DDS profile: a reliable sample a full shared-memory port dropped arrives again
within the monitor's grace for an ended episode (its writer's heartbeat, every 100 ms, asks for it again).

Two child processes (``shm_repair_child.py``) under the shipped profile with a port of 4
messages, three times: the subscriber is stopped (SIGSTOP), the publisher sends 300 messages (all
but a handful are dropped at the stopped reader's full port), then the subscriber goes on and
must have all 300 before half a second passes without one. Under Fast DDS's default heartbeat
(3 s) a burst got the 4 its port held and then nothing: 4 of 5 runs of this test failed (the
profile without its data_writer section).
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from acorn.environment import FASTDDS_PROFILE
from acorn.launcher.config import profile_env
from ros_support import node_env

CHILD = Path(__file__).with_name("shm_repair_child.py")
TIMEOUT_S = 40.0


def start(role: str, env: dict[str, str]) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, str(CHILD), role], env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def expect(process: subprocess.Popen[str], line: str) -> None:
    assert process.stdout is not None
    got = process.stdout.readline().strip()
    assert got == line, f"expected {line!r}, got {got!r}:\n{process.stdout.read() if process.poll() is not None else ''}"


@pytest.mark.ros
def test_a_reliable_sample_a_full_port_dropped_arrives_within_the_monitors_grace(tmp_path: Path, ros_domain: int) -> None:
    from shm_repair_child import BURSTS, COUNT

    shipped = FASTDDS_PROFILE.read_text()
    tiny = re.sub(r"<port_queue_capacity>\d+</port_queue_capacity>", "<port_queue_capacity>4</port_queue_capacity>", shipped)
    assert tiny != shipped
    profile = tmp_path / "tiny_port.xml"
    profile.write_text(tiny)
    env = profile_env(node_env(ros_domain), profile)
    subscriber = start("sub", env)
    publisher = start("pub", env)
    try:
        expect(subscriber, "matched")
        expect(publisher, "matched")
        for _burst in range(BURSTS):
            os.kill(subscriber.pid, signal.SIGSTOP)
            try:
                assert publisher.stdin is not None
                publisher.stdin.write("go\n")
                publisher.stdin.flush()
                expect(publisher, "sent")
            finally:
                os.kill(subscriber.pid, signal.SIGCONT)
            expect(subscriber, str(COUNT))
    finally:
        for process in (subscriber, publisher):
            if process.poll() is None:
                process.kill()
            process.communicate()
