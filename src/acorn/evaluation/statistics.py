"""Confidence intervals for the evaluation report.

SR is a binomial proportion (Wilson score interval); the mean metrics (ACR, ACR-F, AM-J, AM-E)
get a percentile bootstrap over episodes with a fixed seed, so a report is reproducible.
"""

from __future__ import annotations

import math

import numpy as np

from acorn.errors import ConfigError

# Two-sided 95 % normal quantile.
Z_95 = 1.959963984540054


def wilson_interval(successes: int, trials: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval for a success proportion, as fractions in [0, 1].

    Returns ``(nan, nan)`` for zero trials: no data, no interval.
    """
    if successes < 0 or trials < 0 or successes > trials:
        raise ConfigError(f"need 0 <= successes <= trials, got {successes} of {trials}")
    if trials == 0:
        return (math.nan, math.nan)
    proportion = successes / trials
    denominator = 1.0 + z * z / trials
    centre = (proportion + z * z / (2 * trials)) / denominator
    half_width = (
        z * math.sqrt(proportion * (1 - proportion) / trials + z * z / (4 * trials * trials))
    ) / denominator
    return (max(0.0, centre - half_width), min(1.0, centre + half_width))


def bootstrap_mean_interval(
    values: np.ndarray, *, resamples: int = 2000, level: float = 0.95, seed: int = 0
) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of ``values`` (NaNs dropped).

    Returns ``(nan, nan)`` when no finite value is left; a single value gives a zero-width
    interval at that value.
    """
    if not 0.0 < level < 1.0:
        raise ConfigError(f"confidence level must lie in (0, 1), got {level}")
    finite = np.asarray(values, dtype=np.float64)
    finite = finite[np.isfinite(finite)]
    if finite.size == 0:
        return (math.nan, math.nan)
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, finite.size, size=(resamples, finite.size))  # (R, n)
    means = finite[picks].mean(axis=1)  # (R,)
    tail = (1.0 - level) / 2.0
    low, high = np.quantile(means, [tail, 1.0 - tail])
    return (float(low), float(high))
