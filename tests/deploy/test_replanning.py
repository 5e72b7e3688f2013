"""ReplanScheduler: the replanning threshold, fixed or from the measured latency's p99."""

from __future__ import annotations

import pytest

from acorn.deploy.replanning import LATENCY_WINDOW, SETTLING_SAMPLES, ReplanScheduler
from acorn.errors import ConfigError


def test_before_any_measurement_the_initial_latency_sets_the_threshold() -> None:
    scheduler = ReplanScheduler(initial_latency_s=0.05, margin_steps=2)  # ceil(2.5) + 2
    assert scheduler.lead_steps() == 5
    assert scheduler.wants_chunk(5) and not scheduler.wants_chunk(6)


def test_the_automatic_threshold_follows_the_p99_not_the_newest_latency() -> None:
    scheduler = ReplanScheduler(initial_latency_s=1.0, margin_steps=1)
    for _ in range(98):
        scheduler.record(0.030)
    scheduler.record(0.110)
    scheduler.record(0.110)  # the 2 % tail: p99 lands on it
    scheduler.record(0.030)  # newest: a fast one
    assert scheduler.latency_p99_s == pytest.approx(0.110, abs=1e-9)
    assert scheduler.lead_steps() == 6 + 1  # ceil(0.110 / 0.02) + margin


def test_the_initial_estimate_is_a_floor_until_enough_latencies_are_measured() -> None:
    # A run's first latencies were short (a warm-up before the sim ticks, an episode's first
    # chunk); a threshold from them alone let the first episode's plan run out.
    scheduler = ReplanScheduler(initial_latency_s=0.2, margin_steps=2)
    for _ in range(SETTLING_SAMPLES - 1):
        scheduler.record(0.05)
    assert scheduler.lead_steps() == 10 + 2  # still the initial 0.2 s
    scheduler.record(0.05)
    assert scheduler.lead_steps() == 3 + 2  # from the measurements alone
    slow = ReplanScheduler(initial_latency_s=0.2, margin_steps=0)
    slow.record(0.5)  # longer than the estimate: taken at once
    assert slow.lead_steps() == 25


def test_old_latencies_leave_the_window() -> None:
    scheduler = ReplanScheduler(initial_latency_s=0.0, margin_steps=0)
    scheduler.record(0.5)
    for _ in range(LATENCY_WINDOW):
        scheduler.record(0.01)
    assert scheduler.lead_steps() == 1


def test_a_fixed_threshold_ignores_the_latencies() -> None:
    scheduler = ReplanScheduler(threshold_steps=12, initial_latency_s=0.5)
    scheduler.record(2.0)
    assert scheduler.lead_steps() == 12


def test_a_negative_threshold_is_refused() -> None:
    with pytest.raises(ConfigError, match="threshold_steps must be >= 0 steps or None"):
        ReplanScheduler(threshold_steps=-3)
