"""Starting node processes and stopping them so that nothing is left behind.

Each node runs in a process group of its own, so a terminal's Ctrl-C reaches only the launcher,
which then stops the nodes in order; Linux's parent-death signal sends SIGTERM to a node whose
launcher died without cleaning up. Output goes to one log file per node.

By default each node also leads a session of its own (``per-node``). Linux's fair scheduler
groups tasks by session (autogroup): it shares the CPU between sessions first, and a thread's nice
value or SCHED_IDLE then counts only against the threads of its own session. ``shared`` keeps every
node in the launcher's session, one group, where a node under SCHED_IDLE never preempts the sim's
tick and is preempted by it at once (docs/results/realtime/README.md measures both).
"""

from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import threading
import time
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Final, Literal, get_args

_PR_SET_PDEATHSIG = 1

#: Where the launcher starts its nodes: each in a session of its own, or all in the launcher's.
Sessions = Literal["per-node", "shared"]
SESSIONS: Final[tuple[str, ...]] = get_args(Sessions)
DEFAULT_SESSIONS: Final[Sessions] = "per-node"


def _die_with_parent() -> None:  # runs in the child between fork and exec
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass


@dataclass
class NodeProcess:
    """One started node: its name, ``Popen`` handle and log file."""

    name: str
    command: list[str]
    log_path: Path
    popen: subprocess.Popen[bytes]
    started_at: float = field(default_factory=time.monotonic)

    @classmethod
    def start(
        cls, name: str, command: Sequence[str], *, env: Mapping[str, str], log_path: Path,
        sessions: Sessions = DEFAULT_SESSIONS,
    ) -> NodeProcess:
        """Start ``command`` in a process group of its own, leading a new session unless ``sessions``
        is ``shared``, with output to ``log_path``."""
        log_path.parent.mkdir(parents=True, exist_ok=True)
        with open(log_path, "wb") as log:
            popen = subprocess.Popen(
                list(command),
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                env=dict(env),
                start_new_session=sessions == "per-node",
                process_group=None if sessions == "per-node" else 0,
                preexec_fn=_die_with_parent,
            )
        return cls(name, list(command), log_path, popen)

    @property
    def pid(self) -> int:
        return self.popen.pid

    def returncode(self) -> int | None:
        """Exit code, or None while it runs."""
        return self.popen.poll()

    def log_text(self) -> str:
        """Everything the node wrote so far."""
        try:
            return self.log_path.read_text(errors="replace")
        except FileNotFoundError:
            return ""

    def log_tail(self, lines: int = 20) -> str:
        return "\n".join(self.log_text().splitlines()[-lines:])

    def wait_for_output(self, text: str, timeout: float) -> bool:
        """Wait until ``text`` appears in the log; False on timeout or exit."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in self.log_text():
                return True
            if self.returncode() is not None:
                return text in self.log_text()
            time.sleep(0.05)
        return False

    def signal_group(self, signum: int) -> None:
        """Send ``signum`` to the node's process group (the node and anything it started)."""
        try:
            os.killpg(self.popen.pid, signum)
        except ProcessLookupError:
            pass

    def stop(
        self, *, interrupt_timeout: float = 10.0, terminate_timeout: float = 3.0, interrupted: bool = False
    ) -> int:
        """SIGINT, wait; then SIGTERM, wait; then SIGKILL. Returns the exit code.

        ``interrupted``: SIGINT was sent already (by :func:`stop_all`); only wait for it. Also kills
        what is left of the node's process group, so no child outlives it.
        """
        steps = ((signal.SIGINT, interrupt_timeout), (signal.SIGTERM, terminate_timeout))
        for signum, timeout in steps:
            if self.popen.poll() is not None:
                break
            if not (interrupted and signum == signal.SIGINT):
                self.signal_group(signum)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                continue
        if self.popen.poll() is None:
            self.signal_group(signal.SIGKILL)
            self.popen.wait()
        self.signal_group(signal.SIGKILL)  # stragglers of the group, if any
        return int(self.popen.returncode)


def process_alive(pid: int) -> bool:
    """Whether ``pid`` is a running process (a zombie, exited but not yet reaped, is not)."""
    try:
        with open(f"/proc/{pid}/stat") as handle:
            return handle.read().rsplit(")", 1)[-1].split()[0] != "Z"
    except (FileNotFoundError, ProcessLookupError):
        return False


def stop_all(processes: Sequence[NodeProcess], *, interrupt_timeout: float = 10.0) -> dict[str, int]:
    """Stop every process: SIGINT to all at once, then escalate per process. Name -> exit code."""
    for process in processes:
        if process.returncode() is None:
            process.signal_group(signal.SIGINT)
    return {p.name: p.stop(interrupt_timeout=interrupt_timeout, interrupted=True) for p in processes}


_interrupts = 0  # SIGINT / SIGTERM received inside sigterm_as_keyboard_interrupt blocks


def interrupts_received() -> int:
    """How many SIGINT / SIGTERM this process received inside :func:`sigterm_as_keyboard_interrupt`
    blocks: a caller that sees an exception other than KeyboardInterrupt (a C++ extension can turn
    the one its callback raised into its own error) tells an interrupt by the count changing."""
    return _interrupts


@contextmanager
def sigterm_as_keyboard_interrupt() -> Iterator[None]:
    """Within the block, SIGINT and SIGTERM raise KeyboardInterrupt (one clean-up path for both)
    and are counted (:func:`interrupts_received`).

    Off the main thread (where Python cannot install a signal handler) the block runs as is.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        global _interrupts
        _interrupts += 1
        raise KeyboardInterrupt

    previous = {signum: signal.signal(signum, handler) for signum in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for signum, handler_before in previous.items():
            signal.signal(signum, handler_before)
