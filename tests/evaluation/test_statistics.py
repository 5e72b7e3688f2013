import math

import numpy as np
import pytest

from acorn.errors import ConfigError
from acorn.evaluation.statistics import bootstrap_mean_interval, wilson_interval


def test_wilson_interval_matches_hand_computed_value_for_8_of_10() -> None:
    # p = 0.8, n = 10, z = 1.96: centre = (0.8 + 0.19208) / 1.38416 = 0.716738...
    low, high = wilson_interval(8, 10)
    assert low == pytest.approx(0.4901625, abs=1e-6)
    assert high == pytest.approx(0.9433178, abs=1e-6)


def test_wilson_interval_stays_inside_unit_range_at_extremes() -> None:
    assert wilson_interval(0, 5)[0] == 0.0
    assert wilson_interval(5, 5)[1] == pytest.approx(1.0)
    assert wilson_interval(0, 5)[1] > 0.0


def test_wilson_interval_of_no_trials_is_nan() -> None:
    assert all(math.isnan(bound) for bound in wilson_interval(0, 0))


def test_wilson_interval_rejects_more_successes_than_trials() -> None:
    with pytest.raises(ConfigError, match="successes <= trials"):
        wilson_interval(3, 2)


def test_bootstrap_interval_brackets_the_mean_and_is_reproducible() -> None:
    values = np.random.default_rng(3).normal(5.0, 1.0, size=200)
    first = bootstrap_mean_interval(values, seed=1)
    assert first == bootstrap_mean_interval(values, seed=1)
    assert first[0] < values.mean() < first[1]
    # The 95 % interval of a mean of 200 unit-variance draws is about +-0.14 wide.
    assert 0.2 < first[1] - first[0] < 0.4


def test_bootstrap_interval_ignores_nan_and_handles_empty() -> None:
    assert bootstrap_mean_interval(np.array([2.0, np.nan])) == (2.0, 2.0)
    assert all(math.isnan(bound) for bound in bootstrap_mean_interval(np.array([np.nan])))


def test_mcnemar_exact_matches_the_binomial_tail() -> None:
    from acorn.evaluation.statistics import mcnemar_exact

    # b = 1, c = 9: 2 * P(X <= 1), X ~ Bin(10, 1/2) = 2 * 11 / 1024
    assert mcnemar_exact(1, 9) == pytest.approx(22 / 1024)
    assert mcnemar_exact(9, 1) == pytest.approx(22 / 1024)
    assert mcnemar_exact(5, 5) == 1.0
    assert mcnemar_exact(0, 0) == 1.0


def test_paired_bootstrap_finds_a_shift_that_the_pairing_reveals() -> None:
    from acorn.evaluation.statistics import paired_bootstrap_difference

    rng = np.random.default_rng(0)
    base = rng.normal(0.0, 10.0, size=100)  # large spread shared by both policies
    counts = np.ones(100, dtype=bool)
    difference, low, high, p = paired_bootstrap_difference(base, counts, base + 0.5, counts, seed=1)
    assert difference == pytest.approx(0.5)
    assert low == pytest.approx(0.5) and high == pytest.approx(0.5)  # paired: the spread cancels
    assert p == 0.0
    # unpaired halves (different failed sets) widen the interval around the true difference
    difference, low, high, p = paired_bootstrap_difference(base, counts, base + 0.5, np.arange(100) % 2 == 0)
    assert low < difference < high


def test_paired_bootstrap_is_nan_without_counted_episodes() -> None:
    from acorn.evaluation.statistics import paired_bootstrap_difference

    values = np.ones(4)
    result = paired_bootstrap_difference(values, np.zeros(4, dtype=bool), values, np.ones(4, dtype=bool))
    assert all(math.isnan(v) for v in result)
