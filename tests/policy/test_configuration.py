"""ACTConfig validation, presets and JSON round trip."""

from __future__ import annotations

import json

import pytest

from acorn.errors import ConfigError
from acorn.policy.configuration_act import ACTConfig


def test_paper_preset_is_the_papers_setting() -> None:
    config = ACTConfig.paper()
    assert (config.image_size, config.dim_model, config.chunk_size, config.batch_size) == ((480, 640), 512, 100, 32)


def test_acorn_defaults_are_the_papers_hyper_parameters() -> None:
    config = ACTConfig.compact(objective="acorn")
    assert config.huber_delta == 0.124 and config.kl_weight == 10 and config.contrastive_margin == 0.01
    assert config.curriculum_k == 15 and config.negative_sigmas == (0.04, 0.06, 0.08)
    assert config.micro_perturbation_std == 1e-5 and config.use_joint_priority is False


def test_config_round_trips_through_json() -> None:
    config = ACTConfig.compact(objective="acorn", curriculum_k=5.0)
    assert ACTConfig.from_dict(json.loads(config.to_json())) == config


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("objective", "l2", "objective must be"),
        ("n_action_steps", 500, "cannot exceed chunk_size"),
        ("dim_model", 130, "divisible by n_heads"),
        ("huber_delta", 0.0, "huber_delta must be a positive"),
        ("negative_sigmas", (), "negative_sigmas"),
        ("contrastive_margin", -1.0, "contrastive_margin"),
    ],
)
def test_invalid_field_raises_config_error_naming_it(field: str, value: object, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        ACTConfig.compact(**{field: value})


def test_unknown_field_in_dict_is_refused() -> None:
    with pytest.raises(ConfigError, match="unknown ACTConfig fields"):
        ACTConfig.from_dict({**ACTConfig.compact().to_dict(), "colour": "red"})


def test_unknown_preset_lists_the_choices() -> None:
    with pytest.raises(ConfigError, match="available: compact, paper"):
        ACTConfig.preset("huge")


@pytest.mark.parametrize("field", ["image_size", "kl_weight", "use_vae", "objective", "temporal_ensemble_coeff", "dim_model"])
def test_a_missing_field_in_our_config_is_named_not_defaulted(field: str) -> None:
    values = ACTConfig.compact().to_dict()
    del values[field]
    with pytest.raises(ConfigError, match=rf"ACTConfig fields missing: \['{field}'\]"):
        ACTConfig.from_dict(values)


def test_a_lerobot_config_without_a_model_field_gets_lerobots_default() -> None:
    from acorn.policy.configuration_act import LEROBOT_ACT_DEFAULTS

    values = {
        "type": "act", "dim_model": 256, "n_heads": 8,
        "input_features": {"observation.state": {"shape": [14]}, "observation.images.top": {"shape": [3, 96, 128]}},
        "output_features": {"action": {"shape": [14]}},
    }
    config = ACTConfig.from_lerobot_json(values)
    assert config.dim_model == 256 and config.image_size == (96, 128)
    assert (config.chunk_size, config.kl_weight, config.use_vae) == (
        LEROBOT_ACT_DEFAULTS["chunk_size"], LEROBOT_ACT_DEFAULTS["kl_weight"], LEROBOT_ACT_DEFAULTS["use_vae"])
