"""How a stage says something: a level and a line, handed to whoever runs it (a node's logger,
the in-process loop's list), with repeated warnings throttled by the stage itself."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Literal

LogLevel = Literal["info", "warning", "error"]
#: A stage's log sink: ``log(level, text)``.
Log = Callable[[LogLevel, str], None]
#: How often a repeated warning of one kind may be logged [s].
WARN_THROTTLE_S = 2.0


class Throttle:
    """At most one line per ``period_s`` of each kind (the first always passes)."""

    def __init__(self, period_s: float = WARN_THROTTLE_S, clock: Callable[[], float] = time.monotonic) -> None:
        self.period_s = period_s
        self._clock = clock
        self._last: dict[str, float] = {}

    def allows(self, kind: str) -> bool:
        """Whether a line of ``kind`` may be logged now (and, if so, note that it was)."""
        now = self._clock()
        last = self._last.get(kind)
        if last is not None and now - last < self.period_s:
            return False
        self._last[kind] = now
        return True
