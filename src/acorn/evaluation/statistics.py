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


def mcnemar_exact(only_first: int, only_second: int) -> float:
    """Two-sided exact McNemar p-value from the discordant pairs of a paired success table.

    ``only_first``: episodes the first policy solved and the second did not; ``only_second`` the
    reverse. Under the null each discordant pair goes either way with probability 1/2, so the
    p-value is the two-sided binomial tail of ``min(b, c)`` in ``b + c`` trials (1.0 with no
    discordant pair: no evidence either way).
    """
    if only_first < 0 or only_second < 0:
        raise ConfigError(f"discordant counts must be >= 0, got {only_first}, {only_second}")
    trials = only_first + only_second
    if trials == 0:
        return 1.0
    low = min(only_first, only_second)
    tail = sum(math.comb(trials, k) for k in range(low + 1)) / 2.0**trials
    return min(1.0, 2.0 * tail)


def paired_bootstrap_difference(
    first: np.ndarray, first_counts: np.ndarray, second: np.ndarray, second_counts: np.ndarray, *,
    resamples: int = 2000, level: float = 0.95, seed: int = 0,
) -> tuple[float, float, float, float]:
    """Difference of two means taken over the same episodes, with a paired bootstrap.

    Episode ``i`` of ``first`` and of ``second`` is the same seed and noise draw. Each policy's
    mean is over its own counted episodes (``*_counts``: e.g. ACR-F counts failed episodes only),
    so the counted sets may differ; the bootstrap resamples episode indices *jointly* and takes
    ``mean(second) - mean(first)`` in each resample. Returns ``(difference, low, high, p)`` with
    the percentile interval and the two-sided bootstrap p-value ``2 min(P(d <= 0), P(d >= 0))``;
    all NaN when either side counts no finite value.
    """
    if not 0.0 < level < 1.0:
        raise ConfigError(f"confidence level must lie in (0, 1), got {level}")
    a = np.asarray(first, dtype=np.float64)
    b = np.asarray(second, dtype=np.float64)
    if a.shape != b.shape:
        raise ConfigError(f"paired values need the same episodes, got {a.shape} and {b.shape}")
    a_on = np.asarray(first_counts, dtype=bool) & np.isfinite(a)
    b_on = np.asarray(second_counts, dtype=bool) & np.isfinite(b)
    nan = (math.nan, math.nan, math.nan, math.nan)
    if not a_on.any() or not b_on.any():
        return nan
    difference = float(b[b_on].mean() - a[a_on].mean())
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, a.size, size=(resamples, a.size))  # (R, n)
    a_n = a_on[picks].sum(axis=1)  # (R,)
    b_n = b_on[picks].sum(axis=1)
    a_sum = np.where(a_on, a, 0.0)[picks].sum(axis=1)
    b_sum = np.where(b_on, b, 0.0)[picks].sum(axis=1)
    usable = (a_n > 0) & (b_n > 0)  # a resample that drew no counted episode has no mean
    if not usable.any():
        return (difference, math.nan, math.nan, math.nan)
    diffs = b_sum[usable] / b_n[usable] - a_sum[usable] / a_n[usable]
    tail = (1.0 - level) / 2.0
    low, high = np.quantile(diffs, [tail, 1.0 - tail])
    p = min(1.0, 2.0 * min(float((diffs <= 0).mean()), float((diffs >= 0).mean())))
    return (difference, float(low), float(high), p)
