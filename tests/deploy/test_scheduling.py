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

#: Drops CAP_SYS_NICE where setpriv exists: what a process may do without privilege.
UNPRIVILEGED = ["setpriv", "--bounding-set=-sys_nice", "--inh-caps=-sys_nice"] if shutil.which("setpriv") else []


def threads_child(names: str, probe: str, call: str, *, setup: str = "", after: str = "", extra: str = "") -> str:
    """A child script: a thread started before ``call`` and one after it, each reading ``probe``
    once both exist; prints ``repr`` of what ``call`` returned, then ``probe`` of the main thread,
    the earlier and the later one (and ``extra``). ``names``: what it imports from scheduling."""
    return f"""
import os, threading
from acorn.deploy.scheduling import {names}

seen = {{}}
go = threading.Event()
def report(name):
    go.wait()
    seen[name] = {probe}
earlier = threading.Thread(target=report, args=("earlier",))
earlier.start()
{setup}
refused = {call}
later = threading.Thread(target=report, args=("later",))
later.start()
{after}
go.set()
earlier.join(); later.join()
print(repr(refused)); print({probe}, seen["earlier"], seen["later"]{extra})
"""


def run_child(priority: int, prefix: list[str] | None = None) -> tuple[str, list[int]]:
    child = threads_child("current_priority, use_realtime_priority", "current_priority()", f"use_realtime_priority({priority})")
    result = subprocess.run([*(prefix or []), sys.executable, "-c", child],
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


def test_niceness_without_privilege_reaches_every_thread_also_those_started_before_and_after() -> None:
    """Run without CAP_SYS_NICE where setpriv exists (raising one's own nice value needs no privilege)."""
    child = threads_child("current_niceness, use_niceness", "current_niceness()", "use_niceness(7)")
    result = subprocess.run([*UNPRIVILEGED, sys.executable, "-c", child],
                            capture_output=True, text=True, timeout=60, check=True)
    refused, niceness = result.stdout.strip().splitlines()
    assert refused == "''"
    assert [int(value) for value in niceness.split()] == [7, 7, 7]


KEEP_CHILD = """
import os, threading
from acorn.deploy.scheduling import use_idle_scheduling

go = threading.Event()
other = threading.Thread(target=go.wait)
other.start()
refused = use_idle_scheduling(keep=threading.get_native_id())
print(repr(refused)); print(os.sched_getscheduler(0) == os.SCHED_OTHER, os.sched_getscheduler(other.native_id) == os.SCHED_IDLE)
go.set(); other.join()
"""


def test_sched_idle_may_leave_one_thread_as_it_is() -> None:
    """The sim's middleware threads wait; its control tick's thread keeps its scheduling."""
    result = subprocess.run([*UNPRIVILEGED, sys.executable, "-c", KEEP_CHILD],
                            capture_output=True, text=True, timeout=60, check=True)
    refused, kept = result.stdout.strip().splitlines()
    assert refused == "''"
    assert kept.split() == ["True", "True"]


def test_sched_idle_without_privilege_reaches_every_thread_also_those_started_before_and_after() -> None:
    child = threads_child("use_idle_scheduling", "os.sched_getscheduler(0) == os.SCHED_IDLE", "use_idle_scheduling()")
    result = subprocess.run([*UNPRIVILEGED, sys.executable, "-c", child],
                            capture_output=True, text=True, timeout=60, check=True)
    refused, idle = result.stdout.strip().splitlines()
    assert refused == "''"
    assert idle.split() == ["True", "True", "True"]


@pytest.mark.parametrize("niceness", [-1, 20, True])
def test_a_nice_value_outside_0_to_19_is_refused(niceness: int) -> None:
    from acorn.deploy.scheduling import use_niceness

    with pytest.raises(ConfigError, match="nice value here is 0..19"):
        use_niceness(niceness)


def test_a_process_leading_its_session_also_makes_its_autogroup_nicer_without_privilege() -> None:
    """With autogroup, the fair scheduler shares between sessions first: a node in a session of
    its own (the launcher starts each so) must set its session's nice for its own to count."""
    from pathlib import Path

    if not Path("/proc/self/autogroup").exists() or Path("/proc/sys/kernel/sched_autogroup_enabled").read_text().strip() != "1":
        pytest.skip("this kernel does not group the scheduler by session")
    if shutil.which("setsid") is None:
        pytest.skip("setsid (util-linux) is needed to start a session")
    prefix = UNPRIVILEGED
    code = ("from acorn.deploy.scheduling import use_niceness; print(repr(use_niceness(6))); "
            "print(open('/proc/self/autogroup').read().split()[-1:])")
    led = subprocess.run([*prefix, "setsid", "-w", sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert led.stdout.splitlines() == ["''", "['6']"]
    # not leading its session (this test's): the session's nice, shared with the rest of it, is left
    # alone. A process in init's session (a CI runner's may be) is in no autogroup and reads none.
    before = Path("/proc/self/autogroup").read_text().split()[-1:]
    follower = subprocess.run([*prefix, sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert follower.stdout.splitlines() == ["''", repr(before)]


BACKGROUND_CHILD = """
import os, threading
from acorn.deploy.scheduling import current_priority, use_background_thread, use_realtime_priority

def mine():
    return [current_priority(), os.getpriority(os.PRIO_PROCESS, threading.get_native_id())]

refused = use_realtime_priority(%d) if %d else ""
seen = {}
def background():
    seen["refused"] = use_background_thread()
    seen["thread"] = mine()
    child = threading.Thread(target=lambda: seen.__setitem__("child", mine()))
    child.start(); child.join()
thread = threading.Thread(target=background)
thread.start(); thread.join()
print(repr(refused), repr(seen["refused"]), *mine(), *seen["thread"], *seen["child"])
"""


@pytest.mark.parametrize("priority", [0, 41])
def test_a_background_thread_leaves_an_inherited_sched_fifo_while_the_rest_keeps_its_scheduling(
    priority: int,
) -> None:
    """The sim's frame thread: started by a control loop under SCHED_FIFO (or not), it must yield to it."""
    result = subprocess.run([sys.executable, "-c", BACKGROUND_CHILD % (priority, priority)],
                            capture_output=True, text=True, timeout=60, check=True)
    refused, background_refused, *numbers = result.stdout.split()
    if refused != "''":
        pytest.skip(f"this machine does not permit SCHED_FIFO to the tests: {refused}")
    assert background_refused == "''"
    # the calling (main) thread keeps its priority; the background thread and its child: normal scheduling; all nice 0
    assert [int(value) for value in numbers] == [priority, 0, 0, 0, 0, 0]


SLICE_CHILD = threads_child(
    "time_slice_ms, use_time_slice", "time_slice_ms()", "use_time_slice(7.5)",
    setup="ready = threading.Event()\n"
          "idle = threading.Thread(target=lambda: (os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0)), "
          "ready.set(), go.wait()))\nidle.start()\nready.wait()",
    after="idle_policy = os.sched_getscheduler(idle.native_id)", extra=", idle_policy == os.SCHED_IDLE",
)


def test_a_time_slice_without_privilege_reaches_every_normal_thread_and_leaves_an_idle_one() -> None:
    from acorn.deploy.scheduling import time_slice_ms

    if not time_slice_ms():
        pytest.skip("this kernel does not report a task's time slice (custom slices need Linux 6.12+)")
    result = subprocess.run([*UNPRIVILEGED, sys.executable, "-c", SLICE_CHILD],
                            capture_output=True, text=True, timeout=60, check=True)
    refused, values = result.stdout.strip().splitlines()
    assert refused == "''"
    *slices, idle_kept = values.split()
    assert [float(value) for value in slices] == [7.5, 7.5, 7.5]
    assert idle_kept == "True"


@pytest.mark.parametrize("slice_ms", [0.05, 100.5, True])
def test_a_time_slice_outside_what_linux_allows_is_refused(slice_ms: float) -> None:
    from acorn.deploy.scheduling import use_time_slice

    with pytest.raises(ConfigError, match=r"a time slice is 0.1..100 ms"):
        use_time_slice(slice_ms)
