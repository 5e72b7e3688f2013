"""The objective probe on a tiny model and a synthetic dataset: its numbers are what they claim."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from acorn.data.synthetic import write_synthetic_dataset
from acorn.policy.configuration_act import ACTConfig
from acorn.policy.modeling_act import ACTPolicy
from acorn.policy.probes import probe_policy
from acorn.policy.training import open_dataset


@pytest.fixture(scope="module")
def samples(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    root = write_synthetic_dataset(tmp_path_factory.mktemp("probe") / "data", [12, 10], image_size=(64, 64))
    data = open_dataset(root)
    data.root = root  # type: ignore[attr-defined]
    return data, data.make_samples([0, 1], 8, (64, 64))


def _policy(data, **overrides: object) -> ACTPolicy:  # type: ignore[no-untyped-def]
    torch.manual_seed(0)
    stats = {k: {s: torch.as_tensor(np.asarray(v[s], dtype=np.float32)) for s in ("mean", "std")}
             for k, v in data.stats.items()}
    config = ACTConfig(image_size=(64, 64), chunk_size=8, n_action_steps=8, dim_model=32, n_heads=2,
                       dim_feedforward=64, n_encoder_layers=1, n_decoder_layers=1, n_vae_encoder_layers=1,
                       latent_dim=8, objective="acorn", contrastive_margin=5.0, **overrides)  # type: ignore[arg-type]
    return ACTPolicy(config, stats)


def test_prior_error_is_the_mean_absolute_error_of_the_deployed_prediction(samples) -> None:  # type: ignore[no-untyped-def]
    data, chunks = samples
    policy = _policy(data)
    indices = np.arange(6)
    result = probe_policy(policy, chunks, indices, batch_size=3)
    errors = []
    for part in (indices[:3], indices[3:]):
        items = [chunks[int(i)] for i in part]
        batch = {k: torch.stack([item[k] for item in items]) for k in items[0]}
        predicted = policy.predict_action_chunk(batch)  # raw units, latent 0
        keep = ~batch["action_is_pad"]
        errors.append(((predicted - batch["action"]).abs() * keep.unsqueeze(-1)).sum((0, 1)) / keep.sum())
    np.testing.assert_allclose(result["err_prior_raw"], torch.stack(errors).mean(0).numpy(), rtol=1e-4)


def test_element_averaging_scales_the_hinge_gradient_by_one_over_the_action_dims(samples) -> None:  # type: ignore[no-untyped-def]
    data, chunks = samples
    steps = probe_policy(_policy(data), chunks, np.arange(6), seed=3)
    elements = probe_policy(_policy(data, contrastive_average="elements"), chunks, np.arange(6), seed=3)
    assert steps["hinge_active_fraction"] > 0.5  # margin 5: on almost everywhere
    assert elements["grad_ratio"] == pytest.approx(steps["grad_ratio"] / 14, rel=1e-4)
    assert elements["grad_cosine"] == pytest.approx(steps["grad_cosine"], rel=1e-4)
    assert elements["hinge_active_fraction"] == steps["hinge_active_fraction"]


def test_config_default_is_the_literal_reading() -> None:
    config = ACTConfig.compact()
    assert (config.negative_space, config.negative_eta, config.contrastive_distance, config.contrastive_average,
            config.use_contrastive) == ("raw", "per_dimension", "step", "steps", True)


def test_probe_command_reports_every_policy_as_a_table_and_json(tmp_path: Path, samples, capsys) -> None:  # type: ignore[no-untyped-def]
    import json

    from acorn.policy.checkpoint import save_checkpoint
    from acorn.policy.probes import main

    data, _ = samples
    for name in ("one", "two"):
        save_checkpoint(_policy(data), tmp_path / name)
    out = tmp_path / "probe.json"
    assert main(["--policy", f"one={tmp_path / 'one'}", "--policy", f"two={tmp_path / 'two'}", "--data",
                 str(data.root), "--seed", "0", "--samples", "4", "--json", str(out)]) == 0
    results = json.loads(out.read_text())
    assert sorted(results) == ["one", "two"] and results["one"]["samples"] == 4
    assert results["one"]["err_prior"] == results["two"]["err_prior"]  # the same weights
    text = capsys.readouterr().out
    assert "## one: 4 held-out chunks" in text and "| left_arm_waist |" in text
