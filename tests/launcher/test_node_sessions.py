"""Where the launcher starts a node: a process group of its own always (a terminal's Ctrl-C reaches
only the launcher), leading a session of its own (per-node) or in the launcher's (shared, one
autogroup, where SCHED_IDLE counts against the sim's tick)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from acorn.launcher.processes import NodeProcess

#: A child that prints its session and process group, and has a child of its own that waits.
CHILD = "import os, subprocess, sys; subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)']); " \
        "print(os.getsid(0), os.getpgid(0), flush=True); import time; time.sleep(60)"


@pytest.mark.parametrize("sessions", ["per-node", "shared"])
def test_a_node_gets_a_process_group_of_its_own_and_the_session_asked_for_and_stops_with_its_children(
    tmp_path: Path, sessions: str,
) -> None:
    node = NodeProcess.start("child", [sys.executable, "-c", CHILD], env=dict(os.environ),
                             log_path=tmp_path / "child.log", sessions=sessions)  # type: ignore[arg-type]
    try:
        assert node.wait_for_output("\n", timeout=30), node.log_text()
        session, group = (int(value) for value in node.log_text().split())
        assert group == node.pid  # its own process group: killpg reaches it and what it started
        assert session == (node.pid if sessions == "per-node" else os.getsid(0))
        members = [pid for pid in os.listdir("/proc") if pid.isdigit() and _group_of(int(pid)) == node.pid]
        assert len(members) == 2  # the node and its child
    finally:
        node.stop(interrupt_timeout=2, terminate_timeout=2)
    assert not [pid for pid in os.listdir("/proc") if pid.isdigit() and _group_of(int(pid)) == node.pid]


def _group_of(pid: int) -> int | None:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (FileNotFoundError, ProcessLookupError):
        return None
    return int(stat[2]) if stat[0] != "Z" else None  # stat's 5th field, the process group
