"""Observation age and the rule that old observations are not acted on.

Ages are measured on the sim clock: the age of an observation is the newest sim time the node
has seen (``/clock`` or any observation stamp) minus the observation's stamp. In lockstep the sim
waits for the command, so sim time does not move and every age is 0 (deterministic); in real time
sim time follows the wall clock, so an observation that sat in a queue while newer steps were
published is measurably old.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from acorn.errors import ConfigError


@dataclass
class StalenessGate:
    """Tracks the sim clock and refuses observations older than ``max_age_s``.

    Attributes:
        max_age_s: largest accepted observation age [s]; ``math.inf`` accepts everything.
        stale_count: observations refused so far (never reset: a per-run counter).
    """

    max_age_s: float
    stale_count: int = 0
    _now_ns: int | None = None

    def __post_init__(self) -> None:
        if isinstance(self.max_age_s, bool) or not isinstance(self.max_age_s, (int, float)):
            raise ConfigError(f"max_observation_age must be a number of seconds, got {self.max_age_s!r}")
        if math.isnan(self.max_age_s) or self.max_age_s <= 0.0:
            raise ConfigError(f"max_observation_age must be > 0 s, got {self.max_age_s!r}")

    def observe_clock(self, now_ns: int) -> None:
        """Advance the sim clock to ``now_ns`` [ns] (never backwards)."""
        if self._now_ns is None or now_ns > self._now_ns:
            self._now_ns = int(now_ns)

    def reset_clock(self) -> None:
        """Forget the clock (a sim restarted its time, e.g. a new run)."""
        self._now_ns = None

    def age_s(self, stamp_ns: int) -> float:
        """Age [s] of an observation stamped ``stamp_ns``, after seeing that stamp."""
        self.observe_clock(stamp_ns)
        assert self._now_ns is not None  # set by observe_clock just above
        return (self._now_ns - stamp_ns) * 1e-9

    def accept(self, stamp_ns: int) -> tuple[bool, float]:
        """Whether to act on the observation stamped ``stamp_ns``, and its age [s].

        A refused observation is counted in ``stale_count``.
        """
        age = self.age_s(stamp_ns)
        if age > self.max_age_s:
            self.stale_count += 1
            return False, age
        return True, age
