"""Equivalence with LeRobot's own outputs on the dev fixtures (legacy and processor formats)."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file

from acorn.policy.checkpoint import load_act_policy
from acorn.policy.modeling_act import ACTPolicy

FIXTURES = Path(__file__).resolve().parents[3] / "shared" / "fixtures" / "lerobot"
FORMATS = ["legacy", "processor"]
ATOL = 1e-5

pytestmark = pytest.mark.skipif(not FIXTURES.is_dir(), reason="LeRobot fixtures not present")


@pytest.fixture(scope="module", params=FORMATS)
def loaded(request: pytest.FixtureRequest) -> tuple[ACTPolicy, dict[str, torch.Tensor]]:
    folder = FIXTURES / request.param / "dev"
    torch.set_num_threads(2)
    return load_act_policy(folder), load_file(str(folder / "reference.safetensors"))


def _obs(ref: dict[str, torch.Tensor], rows: slice = slice(None)) -> dict[str, torch.Tensor]:
    return {
        "observation.state": ref["input.observation.state"][rows],
        "observation.images.top": ref["input.observation.images.top"][rows],
    }


def test_normalised_inputs_match(loaded: tuple[ACTPolicy, dict[str, torch.Tensor]]) -> None:
    policy, ref = loaded
    norm = policy.normalize_inputs(_obs(ref))
    torch.testing.assert_close(norm["observation.state"], ref["eval.normalized.observation.state"], atol=ATOL, rtol=0)
    torch.testing.assert_close(
        norm["observation.images.top"], ref["eval.normalized.observation.images.top"], atol=ATOL, rtol=0
    )


def test_backbone_feature_map_matches(loaded: tuple[ACTPolicy, dict[str, torch.Tensor]]) -> None:
    policy, ref = loaded
    with torch.no_grad():
        features = policy.model.backbone(policy.normalize_inputs(_obs(ref))["observation.images.top"])
    # The feature map reaches magnitudes of ~10-100; compare relatively.
    torch.testing.assert_close(features, ref["eval.backbone.feature_map"], atol=1e-4, rtol=1e-5)


def test_raw_chunk_matches(loaded: tuple[ACTPolicy, dict[str, torch.Tensor]]) -> None:
    policy, ref = loaded
    policy.eval()
    with torch.no_grad():
        raw = policy.model(policy.normalize_inputs(_obs(ref)))[0]
    torch.testing.assert_close(raw, ref["eval.action_chunk.normalized"], atol=ATOL, rtol=0)


def test_unnormalised_chunk_matches(loaded: tuple[ACTPolicy, dict[str, torch.Tensor]]) -> None:
    policy, ref = loaded
    chunk = policy.predict_action_chunk(_obs(ref))
    torch.testing.assert_close(chunk, ref["eval.action_chunk.unnormalized"], atol=ATOL, rtol=0)


def test_select_action_sequence_with_repeated_input_matches(loaded: tuple[ACTPolicy, dict[str, torch.Tensor]]) -> None:
    policy, ref = loaded
    policy.reset()
    actions = torch.cat([policy.select_action(_obs(ref, slice(0, 1))) for _ in range(25)])  # (25, 14)
    torch.testing.assert_close(actions, ref["select_action.repeat_input0"], atol=1e-4, rtol=1e-4)


def test_select_action_sequence_with_cycled_inputs_matches(loaded: tuple[ACTPolicy, dict[str, torch.Tensor]]) -> None:
    policy, ref = loaded
    policy.reset()
    actions = torch.cat([policy.select_action(_obs(ref, slice(t % 3, t % 3 + 1))) for t in range(25)])
    torch.testing.assert_close(actions, ref["select_action.cycle_inputs"], atol=1e-4, rtol=1e-4)


@pytest.mark.parametrize("mode", ["posterior_mean", "seeded_sample"])
def test_training_loss_matches(loaded: tuple[ACTPolicy, dict[str, torch.Tensor]], mode: str) -> None:
    policy, ref = loaded
    policy.train()
    for module in policy.modules():  # the reference ran with every dropout at 0
        if isinstance(module, torch.nn.Dropout):
            module.p = 0.0
        if isinstance(module, torch.nn.MultiheadAttention):
            module.dropout = 0.0
    batch = dict(_obs(ref), action=ref["train.input.action"], action_is_pad=ref["train.input.action_is_pad"])
    try:
        loss, log = policy(batch, latent_noise=ref[f"train.{mode}.vae_eps"])
    finally:
        policy.eval()
    assert log["l1_loss"] == pytest.approx(ref[f"train.{mode}.l1_loss"].item(), abs=ATOL)
    assert log["kld_loss"] == pytest.approx(ref[f"train.{mode}.kld_loss"].item(), abs=1e-4)
    assert loss.item() == pytest.approx(ref[f"train.{mode}.loss"].item(), abs=1e-3, rel=1e-6)


def test_seeded_sample_with_torch_rng_matches_lerobot_draw(loaded: tuple[ACTPolicy, dict[str, torch.Tensor]]) -> None:
    policy, ref = loaded
    policy.train()
    for module in policy.modules():
        if isinstance(module, torch.nn.Dropout):
            module.p = 0.0
        if isinstance(module, torch.nn.MultiheadAttention):
            module.dropout = 0.0
    batch = dict(_obs(ref), action=ref["train.input.action"], action_is_pad=ref["train.input.action_is_pad"])
    torch.manual_seed(1234)
    try:
        loss, _ = policy(batch)
    finally:
        policy.eval()
    assert loss.item() == pytest.approx(ref["train.seeded_sample.loss"].item(), abs=1e-3, rel=1e-6)


def test_state_dict_keys_equal_lerobot_model_keys() -> None:
    tensors = load_file(str(FIXTURES / "legacy" / "dev" / "model.safetensors"))
    policy = load_act_policy(FIXTURES / "legacy" / "dev")
    expected = {k[len("model."):] for k in tensors if k.startswith("model.")}
    assert set(policy.model.state_dict()) == expected
