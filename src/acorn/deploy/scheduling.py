"""Real-time CPU scheduling for the control loop: the sim's 50 Hz tick ahead of everything else.

On two cores the sim's tick competes with the policy's chunk inference, the noise node, the
monitor and the recorder. A robot's controller runs at a real-time priority for this reason
(ros2_control's controller manager asks for SCHED_FIFO 50); :func:`use_realtime_priority` does
the same for a whole process: every thread it has (rclpy's executor, the middleware's threads)
and, by inheritance, every thread it starts later. It needs CAP_SYS_NICE (root, or
``docker run --cap-add SYS_NICE``) or an rtprio limit (``ulimit -r``); without one it changes
nothing and says so.
"""

from __future__ import annotations

import os
from pathlib import Path

from acorn.errors import ConfigError

#: The priority ros2_control's controller manager uses for its update loop.
DEFAULT_PRIORITY = 50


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
    threads = [int(task.name) for task in Path("/proc/self/task").iterdir()] or [0]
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


def current_priority() -> int:
    """The SCHED_FIFO/SCHED_RR priority of the calling thread (0 under normal scheduling)."""
    if not hasattr(os, "sched_getscheduler"):
        return 0
    if os.sched_getscheduler(0) not in (os.SCHED_FIFO, os.SCHED_RR):
        return 0
    return int(os.sched_getparam(0).sched_priority)
