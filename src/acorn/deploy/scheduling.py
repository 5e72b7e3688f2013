"""Real-time CPU scheduling for the control loop: the sim's 50 Hz tick ahead of everything else.

On two cores the sim's tick competes with the policy's chunk inference, the noise node, the
monitor and the recorder. A robot's controller runs at a real-time priority for this reason
(ros2_control's controller manager asks for SCHED_FIFO 50); :func:`use_realtime_priority` does
the same for a whole process: every thread it has (rclpy's executor, the middleware's threads)
and, by inheritance, every thread it starts later. It needs CAP_SYS_NICE (root, or
``docker run --cap-add SYS_NICE``) or an rtprio limit (``ulimit -r``); without one it changes
nothing and says so.

Without privileges a process may still make itself *nicer* (:func:`use_niceness`): the work
that can wait (the policy's chunk inference, the noise node, the monitor's recording) at a nice
value of 10 weighs about a tenth of the sim's tick under Linux's fair scheduler, so the tick is
served first when both cores are busy. That is what a robot PC that grants no real-time priority
allows. Where the kernel groups processes by session (autogroup), a nice value counts only
inside the session, so a process leading its own session also sets the session's.

A process may also move itself, unprivileged, to the SCHED_IDLE policy (:func:`use_idle_scheduling`,
a node's ``scheduler`` parameter): a normal task that wakes on a core an idle-policy task runs on
preempts it at once, and the kernel counts a core running only such tasks as free when it places
a waking task; the idle-policy process still gets the CPU time the others leave. That rule holds
between tasks of one autogroup only, so it counts against the sim's tick where every node is in one
session (the launcher's ``--sessions shared``), and the sim's own middleware threads can wait too
(``use_idle_scheduling(keep=...)``). :func:`use_time_slice` asks the fair scheduler for a longer
time slice. Each was traced and measured: docs/results/realtime/README.md.
"""

from __future__ import annotations

import ctypes
import errno
import functools
import os
import platform
import struct
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any, Final, Literal, get_args

from acorn.deploy.parameters import ParameterSpec, in_range, one_of
from acorn.errors import ConfigError

#: The priority ros2_control's controller manager uses for its update loop.
DEFAULT_PRIORITY = 50
#: The nicest (lowest-priority) nice value Linux has.
MAX_NICENESS = 19
#: The launcher's default nice value in real time for the work that can wait
#: (RunConfig.background_nice): 0, every node equal as before it existed; 10 lowered the sim's
#: worst-episode tick p99 by 4-5 ms but did not reach 22 ms (docs/results/realtime/README.md).
BACKGROUND_NICENESS = 0
#: The ``nice`` parameter of the nodes whose work can wait in real time (policy, noise, monitor):
#: the sim executes the plan it holds at every tick; they need only keep a plan ahead of it.
NICE_PARAMETER = ParameterSpec(
    "nice", 0, f"nice value of the node's process (0..{MAX_NICENESS}; any process may lower its own priority: "
               "in real time the sim's control tick is then served first when the cores are busy)",
    in_range(0, MAX_NICENESS, integer=True),
)

#: The scheduling policies a node of the stack may take without privilege (its ``scheduler``
#: parameter): ``normal`` (SCHED_OTHER at its nice value) or ``idle`` (SCHED_IDLE).
Scheduler = Literal["normal", "idle"]
SCHEDULERS: Final[tuple[str, ...]] = get_args(Scheduler)
#: The nodes' default scheduling policy, which the launcher keeps in real time for the work that
#: can wait unless told otherwise (RunConfig.background_scheduler): normal, as before it existed.
BACKGROUND_SCHEDULER: Final[Scheduler] = "normal"
SCHEDULER_PARAMETER = ParameterSpec(
    "scheduler", BACKGROUND_SCHEDULER, "Linux scheduling policy of the node's process: normal, or idle (SCHED_IDLE, "
                                       "needs no privilege: in real time the sim's control tick preempts it at once "
                                       "when it wakes; it still gets the CPU time the others leave)",
    one_of(*SCHEDULERS),
)


def thread_ids() -> list[int]:
    """The ids of this process's threads now (Linux keeps a scheduling policy and a nice value per thread)."""
    return [int(task.name) for task in Path("/proc/self/task").iterdir()]


def use_realtime_priority(priority: int = DEFAULT_PRIORITY) -> str:
    """Run every thread of this process under SCHED_FIFO at ``priority`` (1..99).

    Returns:
        "" when every thread got it, else why not (what to do), with the scheduling unchanged.

    Raises:
        ConfigError: ``priority`` outside 1..99.
    """
    if isinstance(priority, bool) or not 1 <= priority <= 99:
        raise ConfigError(f"a SCHED_FIFO priority is 1..99, got {priority!r}")
    if not hasattr(os, "sched_setscheduler"):
        return "this platform has no SCHED_FIFO"
    threads = thread_ids() or [0]
    changed: list[int] = []
    for thread in threads:
        try:
            os.sched_setscheduler(thread, os.SCHED_FIFO, os.sched_param(priority))
        except ProcessLookupError:  # the thread ended meanwhile
            continue
        except PermissionError:
            for done in changed:  # all or nothing: a half-real-time process is harder to reason about
                try:
                    os.sched_setscheduler(done, os.SCHED_OTHER, os.sched_param(0))
                except ProcessLookupError:
                    pass
            return (
                f"not permitted to use SCHED_FIFO {priority}: grant CAP_SYS_NICE (docker run --cap-add SYS_NICE) "
                "or an rtprio limit (ulimit -r), or set realtime_priority to 0"
            )
        changed.append(thread)
    return ""


def use_background_thread() -> str:
    """Make the calling thread (and the threads it starts) run under normal scheduling: a SCHED_FIFO
    it inherited is left (that needs no privilege); its nice value stays as it is (a nicer frame
    thread was measured to drop frames without lowering the tick's p99: docs/results/realtime/).

    Returns:
        "" when done, else why not.
    """
    if hasattr(os, "sched_setscheduler") and os.sched_getscheduler(0) != os.SCHED_OTHER:
        try:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        except PermissionError as error:
            return f"not permitted to leave SCHED_FIFO: {error}"
    return ""


def use_idle_scheduling(*, keep: int | None = None, threads: Iterable[int] | None = None) -> str:
    """Run every thread of this process (and, by inheritance, every thread it starts later) under
    SCHED_IDLE, but the thread ``keep`` (a native thread id: the sim's control tick, whose
    middleware threads wait while it keeps its own scheduling). ``threads``: only these (native
    ids; the launcher's own middleware threads, not the threads its caller had). Needs no privilege
    (leaving it again does).

    Returns:
        "" when every thread got it, else why not.
    """
    if not hasattr(os, "SCHED_IDLE"):
        return "this platform has no SCHED_IDLE"
    for thread in thread_ids() if threads is None else threads:
        if thread == keep:
            continue
        try:
            os.sched_setscheduler(thread, os.SCHED_IDLE, os.sched_param(0))
        except ProcessLookupError:  # the thread ended meanwhile
            continue
        except PermissionError as error:  # e.g. a seccomp profile that forbids it
            return f"not permitted to use SCHED_IDLE: {error}"
    return ""


#: The CPU time slices Linux's fair scheduler (EEVDF, 6.12+) lets a task ask for [ms]; 0: its own.
TIME_SLICE_RANGE_MS: Final = (0.1, 100.0)
#: ``sched_setattr`` / ``sched_getattr`` (Python's os has neither) per machine.
_SCHED_ATTR_SYSCALLS: Final = {"x86_64": (314, 315), "aarch64": (274, 275)}
#: struct sched_attr (SCHED_ATTR_SIZE_VER1): size, policy, flags, nice, priority, runtime, deadline,
#: period, util_min, util_max.
_SCHED_ATTR: Final = struct.Struct("IIQiIQQQII")


@functools.cache  # use_time_slice reads each thread's slice back: libc is loaded once
def _sched_attr_calls() -> tuple[Any, int, int] | None:
    """libc and the two syscall numbers, or None where this machine has neither."""
    numbers = _SCHED_ATTR_SYSCALLS.get(platform.machine())
    if numbers is None or not sys.platform.startswith("linux"):
        return None
    return ctypes.CDLL(None, use_errno=True), numbers[0], numbers[1]


def time_slice_ms(thread: int = 0) -> float:
    """The fair-scheduler time slice ``thread`` (0: the calling one) has [ms]; 0 where the kernel
    does not say (before 6.12, or a real-time thread)."""
    calls = _sched_attr_calls()
    if calls is None:
        return 0.0
    libc, _, getattr_call = calls
    buffer = ctypes.create_string_buffer(_SCHED_ATTR.size)
    if libc.syscall(getattr_call, thread, buffer, _SCHED_ATTR.size, 0) != 0:
        return 0.0
    _size, policy, _flags, _nice, _priority, runtime_ns, *_ = _SCHED_ATTR.unpack(buffer.raw)
    return runtime_ns / 1e6 if policy in (os.SCHED_OTHER, os.SCHED_BATCH) else 0.0


def use_time_slice(slice_ms: float) -> str:
    """Ask Linux's fair scheduler for a CPU time slice of ``slice_ms`` for every thread of this
    process under normal scheduling (and, by inheritance, those it starts later); needs no
    privilege, and leaves policy and nice values as they are.

    Under EEVDF a running task keeps its core until its slice is used up; then any task that woke
    meanwhile and is owed CPU time may take it. The sim's tick works about a millisecond per step,
    near the default slice (1.4 ms on the machine measured). A 10 ms slice cut the tick's waits in a
    scheduler trace, but gave no gain in the bench once the sim's middleware threads waited under
    SCHED_IDLE too (docs/results/realtime/README.md): an option, off by default.

    Returns:
        "" when every such thread has it, else why not (the scheduling unchanged where refused).

    Raises:
        ConfigError: ``slice_ms`` outside 0.1..100 ms.
    """
    low, high = TIME_SLICE_RANGE_MS
    if isinstance(slice_ms, bool) or not low <= slice_ms <= high:
        raise ConfigError(f"a time slice is {low:g}..{high:g} ms (what Linux lets a task ask for), got {slice_ms!r}")
    calls = _sched_attr_calls()
    if calls is None:
        return f"this platform ({sys.platform} {platform.machine()}) has no sched_setattr"
    libc, setattr_call, _ = calls
    runtime_ns = round(slice_ms * 1e6)
    for thread in thread_ids():
        try:
            policy = os.sched_getscheduler(thread)
            if policy not in (os.SCHED_OTHER, os.SCHED_BATCH):  # real time or idle: no fair slice to ask for
                continue
            attributes = _SCHED_ATTR.pack(_SCHED_ATTR.size, policy, 0, os.getpriority(os.PRIO_PROCESS, thread), 0,
                                          runtime_ns, 0, 0, 0, 0)
        except ProcessLookupError:  # the thread ended meanwhile
            continue
        if libc.syscall(setattr_call, thread, ctypes.create_string_buffer(attributes, _SCHED_ATTR.size), 0) != 0:
            error = ctypes.get_errno()
            if error == errno.ESRCH:
                continue
            return f"not permitted to set a {slice_ms:g} ms time slice: {os.strerror(error)}"
        if abs(time_slice_ms(thread) - slice_ms) > 1e-3:
            return (f"this kernel ({platform.release()}) keeps its own time slice (a task may choose one from "
                    "Linux 6.12 on); time_slice_ms changes nothing here")
    return ""


def current_priority() -> int:
    """The SCHED_FIFO/SCHED_RR priority of the calling thread (0 under normal scheduling)."""
    if not hasattr(os, "sched_getscheduler"):
        return 0
    if os.sched_getscheduler(0) not in (os.SCHED_FIFO, os.SCHED_RR):
        return 0
    return int(os.sched_getparam(0).sched_priority)


def use_niceness(niceness: int) -> str:
    """Lower this process's CPU priority to nice ``niceness`` (0..19): every thread it has and,
    by inheritance, every thread it starts later. Needs no privilege (a thread already nicer is
    left as it is).

    Returns:
        "" when done, else why not (the scheduling unchanged).

    Raises:
        ConfigError: ``niceness`` outside 0..19.
    """
    if isinstance(niceness, bool) or not 0 <= niceness <= MAX_NICENESS:
        raise ConfigError(f"a nice value here is 0..{MAX_NICENESS} (higher: lower priority), got {niceness!r}")
    if not hasattr(os, "setpriority"):
        return "this platform has no nice values"
    # PRIO_PROCESS with a thread id sets that thread's nice value.
    for thread in thread_ids():
        try:
            if os.getpriority(os.PRIO_PROCESS, thread) < niceness:
                os.setpriority(os.PRIO_PROCESS, thread, niceness)
        except ProcessLookupError:  # the thread ended meanwhile
            continue
        except PermissionError as error:
            return f"not permitted to set nice {niceness}: {error}"
    return _autogroup_niceness(niceness)


def _autogroup_niceness(niceness: int) -> str:
    """With the kernel's autogroup on, the fair scheduler shares the CPU between sessions first
    and a thread's nice counts only inside its session: a node started in a session of its own
    (the launcher starts each so) weighs as much as the sim's whatever its nice. The session's
    own nice is then set, but only where this process leads its session (what else is in it is
    this process's own children, not, say, the sim started from the same shell)."""
    group = Path("/proc/self/autogroup")
    enabled = Path("/proc/sys/kernel/sched_autogroup_enabled")
    try:
        if not group.exists() or enabled.read_text().strip() != "1" or os.getsid(0) != os.getpid():
            return ""
        current = int(group.read_text().split("nice")[-1])
        if current < niceness:
            group.write_text(f"{niceness}\n")
    except (OSError, ValueError) as error:
        return f"not permitted to set the nice value of this session's autogroup ({group}): {error}"
    return ""


def current_niceness() -> int:
    """The calling thread's nice value."""
    import threading

    return os.getpriority(os.PRIO_PROCESS, threading.get_native_id()) if hasattr(os, "getpriority") else 0
