import math

import numpy as np
import pytest

from acorn.deploy.monitoring import HaltRule, InputWatchdog, JumpTracker, Level, Thresholds
from acorn.errors import ConfigError


def test_values_under_every_threshold_are_ok():
    thresholds = Thresholds(am_j_warn=0.1, am_j_error=0.5)
    assert thresholds.classify({"am_j_step": 0.05}) == (Level.OK, [])


def test_value_between_warn_and_error_warns_with_a_reason():
    level, reasons = Thresholds(am_j_warn=0.1, am_j_error=0.5).classify({"am_j_step": 0.2})
    assert level == Level.WARN and reasons == ["am_j_step 0.2 > 0.1"]


def test_the_worst_term_sets_the_level():
    thresholds = Thresholds(am_e_warn=0.01, am_e_error=0.02, latency_warn_ms=50, latency_error_ms=100)
    level, reasons = thresholds.classify({"am_e_step": 0.015, "inference_latency_ms": 250.0})
    assert level == Level.ERROR and len(reasons) == 2


def test_nan_terms_are_skipped():
    assert Thresholds(am_j_warn=0.1, am_j_error=0.2).classify({"am_j_step": math.nan})[0] == Level.OK


def test_warn_above_error_is_refused():
    with pytest.raises(ConfigError, match="am_j_warn"):
        Thresholds(am_j_warn=1.0, am_j_error=0.5)


def test_halt_fires_after_n_consecutive_steps_over_the_threshold_only():
    rule = HaltRule(enabled=True, metric="am_j_step", threshold=0.3, steps=3)
    values = [0.5, 0.5, 0.1, 0.5, 0.5, 0.5, 0.5]
    fired = [rule.update({"am_j_step": v}) is not None for v in values]
    assert fired == [False, False, False, False, False, True, False]  # once per episode


def test_halt_reason_names_metric_threshold_and_run():
    rule = HaltRule(enabled=True, metric="chunk_jump", threshold=0.2, steps=2)
    rule.update({"chunk_jump": 0.3})
    assert rule.update({"chunk_jump": 0.4}) == "chunk_jump > 0.2 for 2 consecutive steps (last 0.4)"


def test_disabled_halt_never_fires():
    rule = HaltRule(enabled=False, threshold=0.0, steps=1)
    assert rule.update({"am_j_step": 10.0}) is None


def test_halt_rearms_after_reset():
    rule = HaltRule(enabled=True, threshold=0.0, steps=1)
    assert rule.update({"am_j_step": 1.0}) is not None
    rule.reset()
    assert rule.update({"am_j_step": 1.0}) is not None


def test_unknown_halt_metric_is_refused_with_the_choices():
    with pytest.raises(ConfigError, match="am_j_step, am_e_step, chunk_jump"):
        HaltRule(metric="speed")


def test_jump_is_the_norm_of_the_action_difference():
    tracker = JumpTracker()
    assert tracker.update(np.zeros(14)) == 0.0
    action = np.zeros(14)
    action[[0, 1]] = [3.0, 4.0]
    assert tracker.update(action) == 5.0
    tracker.reset()
    assert tracker.update(np.ones(14)) == 0.0


def test_watchdog_is_stale_before_any_input_and_after_the_timeout():
    watchdog = InputWatchdog(timeout_s=1.0)
    assert watchdog.is_stale(0.0)
    watchdog.feed(10.0)
    assert not watchdog.is_stale(10.9)
    assert watchdog.is_stale(11.1)
