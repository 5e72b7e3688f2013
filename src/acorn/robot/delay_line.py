"""A fixed one-way delay in user space: what this kernel's missing netem would add to a link.

Each item pushed is handed to its ``send`` callback ``delay_s`` after it was pushed, in push order,
by one worker thread (a heap of due times and a condition variable; no polling). Used by the
ROS package's delaying relay tool to hold every message crossing a simulated network link. The
hold is measured per item (:attr:`DelayLine.holds_s`) so a benchmark reports the latency it got,
not only the one it asked for.
"""

from __future__ import annotations

import heapq
import itertools
import threading
import time
from collections.abc import Callable


class DelayLine:
    """See the module docstring. ``close()`` stops the worker; items not due yet are dropped."""

    def __init__(self, delay_s: float, clock: Callable[[], float] = time.monotonic) -> None:
        if not delay_s >= 0.0:
            raise ValueError(f"a delay must be >= 0 s, got {delay_s}")
        self.delay_s = float(delay_s)
        self._clock = clock
        self._heap: list[tuple[float, int, float, Callable[[], None]]] = []
        self._order = itertools.count()
        self._wake = threading.Condition()
        self._closed = False
        self.holds_s: list[float] = []
        self.errors = 0
        self._worker = threading.Thread(target=self._run, name="delay-line", daemon=True)
        self._worker.start()

    def push(self, send: Callable[[], None]) -> None:
        now = self._clock()
        with self._wake:
            heapq.heappush(self._heap, (now + self.delay_s, next(self._order), now, send))
            self._wake.notify()

    def close(self) -> None:
        with self._wake:
            self._closed = True
            self._wake.notify()
        self._worker.join(timeout=2.0)

    def _run(self) -> None:
        while True:
            with self._wake:
                while not self._closed and (not self._heap or self._heap[0][0] > self._clock()):
                    timeout = None if not self._heap else max(0.0, self._heap[0][0] - self._clock())
                    self._wake.wait(timeout)
                if self._closed:
                    return
                _due, _order, pushed, send = heapq.heappop(self._heap)
            try:
                send()
            except Exception:  # a send that fails (a publisher gone at shutdown) must not stop the line
                self.errors += 1
            self.holds_s.append(self._clock() - pushed)
