"""The paper's noise scheme: presets, validation, statistics and determinism."""

from __future__ import annotations

import numpy as np
import pytest

from acorn.errors import ConfigError
from acorn.noise import NOISE_PRESETS, NoiseSpec, draw_event, perturb, perturb_points

ACTION = np.linspace(-1.0, 1.0, 14)


def test_presets_match_the_paper() -> None:
    assert NOISE_PRESETS == {
        "none": (0.0, 0.0),
        "light": (0.1, 0.04),
        "normal": (0.2, 0.06),
        "heavy": (0.3, 0.08),
    }
    assert NoiseSpec.parse("NORMAL") == NoiseSpec("normal", 0.2, 0.06)


def test_unknown_preset_lists_the_choices() -> None:
    with pytest.raises(ConfigError, match="none, light, normal, heavy"):
        NoiseSpec.parse("extreme")


def test_a_level_is_named_by_its_preset_or_as_p_and_sigma() -> None:
    assert NoiseSpec.from_text("Heavy") == NoiseSpec("heavy", 0.3, 0.08)
    custom = NoiseSpec.from_text("sigma=0.05, p=0.25")
    assert custom == NoiseSpec("custom", 0.25, 0.05) and custom.label == "custom-p0.25-s0.05"
    assert NoiseSpec.from_text("normal").label == "normal"


@pytest.mark.parametrize(("text", "message"), [
    ("p=0.25", "needs both p and sigma"),
    ("p=0.2,sigma=0.1,p=0.3", "give a preset"),
    ("p=0.2,beta=0.1", "give a preset"),
    ("p=0.2,sigma=wide", "sigma='wide' is not a number"),
    ("p=1.5,sigma=0.1", "must be a probability in"),
    ("extreme", "unknown noise preset 'extreme'"),
])
def test_a_level_that_is_neither_is_refused_saying_why(text: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        NoiseSpec.from_text(text)


@pytest.mark.parametrize("p", [-0.1, 1.5, float("nan")])
def test_probability_outside_unit_interval_is_rejected(p: float) -> None:
    with pytest.raises(ConfigError, match="p must be a probability"):
        NoiseSpec.custom(p, 0.05)


@pytest.mark.parametrize("sigma", [-0.01, float("inf")])
def test_negative_or_infinite_sigma_is_rejected(sigma: float) -> None:
    with pytest.raises(ConfigError, match="sigma must be"):
        NoiseSpec.custom(0.5, sigma)


def test_wrong_action_shape_is_rejected() -> None:
    with pytest.raises(ConfigError, match=r"\(14,\) action"):
        perturb(np.zeros(7), NoiseSpec.parse("light"), seed=0, step=0)


def test_activation_rate_and_beta_spread_match_p_and_sigma() -> None:
    spec = NoiseSpec.parse("heavy")
    events = [draw_event(spec, seed=3, step=k) for k in range(20_000)]
    rate = np.mean([e.activated for e in events])
    betas = np.array([e.beta for e in events if e.activated])
    # binomial std of the rate: sqrt(0.3*0.7/20000) ~ 0.0032; 4 sigma bounds
    assert abs(rate - 0.3) < 0.013
    assert abs(betas.std() - 0.08) < 0.004
    assert abs(betas.mean()) < 0.004
    assert all(e.beta == 0.0 for e in events if not e.activated)


def test_noised_action_is_one_plus_beta_times_action() -> None:
    spec = NoiseSpec.custom(1.0, 0.1)
    noised, event = perturb(ACTION, spec, seed=1, step=5)
    assert event.activated
    np.testing.assert_array_equal(noised, (1.0 + event.beta) * ACTION)


def test_none_preset_never_changes_the_action() -> None:
    spec = NoiseSpec.parse("none")
    for step in range(200):
        noised, event = perturb(ACTION, spec, seed=7, step=step)
        assert not event.activated
        np.testing.assert_array_equal(noised, ACTION)


def test_same_seed_and_step_give_the_same_noise_in_any_order() -> None:
    spec = NoiseSpec.parse("normal")
    forward = [perturb(ACTION, spec, seed=11, step=k) for k in range(100)]
    backward = [perturb(ACTION, spec, seed=11, step=k) for k in reversed(range(100))][::-1]
    for (a, ea), (b, eb) in zip(forward, backward, strict=True):
        assert ea == eb
        np.testing.assert_array_equal(a, b)


def test_different_seeds_give_different_noise() -> None:
    spec = NoiseSpec.custom(1.0, 0.06)
    first = [draw_event(spec, seed=1, step=k).beta for k in range(50)]
    second = [draw_event(spec, seed=2, step=k).beta for k in range(50)]
    assert first != second


def test_input_action_is_not_modified() -> None:
    action = ACTION.copy()
    perturb(action, NoiseSpec.custom(1.0, 0.5), seed=0, step=0)
    np.testing.assert_array_equal(action, ACTION)


def test_each_point_of_a_plan_gets_the_noise_of_its_own_step() -> None:
    spec = NoiseSpec.parse("heavy")
    points = np.random.default_rng(3).uniform(-1.0, 1.0, size=(30, 14))  # steps 12..41
    noised, events = perturb_points(points, spec, seed=1000, first_step=12)
    assert len(events) == 30 and any(e.activated for e in events)
    for k, row in enumerate(points):
        event = draw_event(spec, seed=1000, step=12 + k)
        expected = (1.0 + event.beta) * row if event.activated else row
        assert events[k] == event
        np.testing.assert_array_equal(noised[k], expected)
        np.testing.assert_array_equal(noised[k], perturb(row, spec, seed=1000, step=12 + k)[0])


def test_a_step_gets_the_same_noise_from_overlapping_plans() -> None:
    spec = NoiseSpec.parse("normal")
    points = np.random.default_rng(4).uniform(-1.0, 1.0, size=(20, 14))  # one plan for steps 5..24
    early, _ = perturb_points(points, spec, seed=7, first_step=5)
    late, _ = perturb_points(points[8:], spec, seed=7, first_step=13)  # its tail, replanned from step 13
    np.testing.assert_array_equal(early[8:], late)
