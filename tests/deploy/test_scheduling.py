"""The control loop's real-time scheduling: every thread of the process, all or nothing, said when refused.

Each case runs in a child process, so this test process never runs under SCHED_FIFO.
"""

from __future__ import annotations

import shutil
import subprocess
import sys

import pytest

from acorn.deploy.scheduling import use_realtime_priority
from acorn.errors import ConfigError

CHILD = """
import threading
from acorn.deploy.scheduling import current_priority, use_realtime_priority

seen = {}
go = threading.Event()
def report(name):
    go.wait()
    seen[name] = current_priority()
earlier = threading.Thread(target=report, args=("earlier",))
earlier.start()
refused = use_realtime_priority(%d)
later = threading.Thread(target=report, args=("later",))
later.start()
go.set()
earlier.join(); later.join()
print(repr(refused)); print(current_priority(), seen["earlier"], seen["later"])
"""


def run_child(priority: int, prefix: list[str] | None = None) -> tuple[str, list[int]]:
    result = subprocess.run([*(prefix or []), sys.executable, "-c", CHILD % priority],
                            capture_output=True, text=True, timeout=60, check=True)
    refused, priorities = result.stdout.strip().splitlines()
    return refused, [int(value) for value in priorities.split()]


def test_every_thread_of_the_process_runs_at_the_priority_also_those_started_before_and_after() -> None:
    refused, priorities = run_child(37)
    if refused != "''":
        pytest.skip(f"this machine does not permit SCHED_FIFO to the tests: {refused}")
    assert priorities == [37, 37, 37]


@pytest.mark.skipif(shutil.which("setpriv") is None, reason="setpriv (util-linux) is needed to drop CAP_SYS_NICE")
def test_without_the_permission_nothing_changes_and_the_reason_says_what_to_grant() -> None:
    refused, priorities = run_child(37, ["setpriv", "--bounding-set=-sys_nice", "--inh-caps=-sys_nice"])
    assert "not permitted to use SCHED_FIFO 37" in refused and "CAP_SYS_NICE" in refused
    assert priorities == [0, 0, 0]


@pytest.mark.parametrize("priority", [0, 100, True])
def test_a_priority_outside_1_to_99_is_refused(priority: int) -> None:
    with pytest.raises(ConfigError, match="SCHED_FIFO priority is 1..99"):
        use_realtime_priority(priority)
