"""When to ask for the next chunk in real time: before the plan runs out, by the measured latency.

LeRobot's async inference asks for the next chunk when the robot's action queue falls below a
threshold; here the threshold is in control steps: the next chunk is requested when the planned
steps left fall to ``threshold_steps``. Left automatic (None) it is the steps an inference takes
at its p99 over the recent ones, plus ``margin_steps``, so a chunk requested then lands before
the plan ends in 99 % of the cases and the sim never runs out of points. The initial estimate
stays a floor until :data:`SETTLING_SAMPLES` latencies are measured: a run's first inferences
(a warm-up before the sim ticks, an episode's first chunk) were faster than those that followed,
and a threshold taken from them alone let the first episode's plans run out (measured:
docs/results/realtime/README.md, "the first episode's lead").
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from acorn.errors import ConfigError
from acorn.sim.constants import DT

#: Latencies the p99 is taken over (the newest ones).
LATENCY_WINDOW = 200
#: Latencies measured before the threshold follows them alone (until then the initial estimate
#: is a floor).
SETTLING_SAMPLES = 10


class ReplanScheduler:
    """The replanning threshold of one policy: fixed, or from the latencies measured so far."""

    def __init__(
        self,
        *,
        threshold_steps: int | None = None,
        initial_latency_s: float = 0.2,
        margin_steps: int = 2,
        period_s: float = DT,
    ) -> None:
        if threshold_steps is not None and (isinstance(threshold_steps, bool) or threshold_steps < 0):
            raise ConfigError(f"threshold_steps must be >= 0 steps or None (automatic), got {threshold_steps!r}")
        if not math.isfinite(initial_latency_s) or initial_latency_s < 0:
            raise ConfigError(f"initial_latency_s must be a finite number >= 0, got {initial_latency_s!r}")
        if margin_steps < 0:
            raise ConfigError(f"margin_steps must be >= 0, got {margin_steps!r}")
        self.threshold_steps = threshold_steps
        self.margin_steps = margin_steps
        self.period_s = period_s
        self._initial_latency_s = initial_latency_s
        self._latencies: deque[float] = deque(maxlen=LATENCY_WINDOW)

    def record(self, latency_s: float) -> None:
        """One measured inference latency [s]."""
        self._latencies.append(float(latency_s))

    @property
    def latency_p99_s(self) -> float:
        """p99 of the recent latencies [s], at least the initial estimate while fewer than
        :data:`SETTLING_SAMPLES` are measured (the initial estimate before any)."""
        if not self._latencies:
            return self._initial_latency_s
        p99 = float(np.percentile(np.fromiter(self._latencies, float), 99))
        if len(self._latencies) < SETTLING_SAMPLES:
            return max(p99, self._initial_latency_s)
        return p99

    def lead_steps(self) -> int:
        """The threshold now: planned steps left at (or below) which the next chunk is asked for."""
        if self.threshold_steps is not None:
            return self.threshold_steps
        return math.ceil(self.latency_p99_s / self.period_s) + self.margin_steps

    def wants_chunk(self, remaining_steps: int) -> bool:
        """Whether a plan with ``remaining_steps`` steps left should be replanned now."""
        return remaining_steps <= self.lead_steps()
