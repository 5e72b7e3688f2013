"""`acorn export CKPT --lerobot OUT`: LeRobot's processor-format checkpoint, checked against the fixture."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from safetensors import safe_open
from safetensors.torch import load_file

from acorn.cli import main
from acorn.errors import CheckpointError
from acorn.policy.checkpoint import load_act_policy, save_checkpoint
from acorn.policy.lerobot_export import save_lerobot_checkpoint
from acorn.policy.modeling_act import ACTPolicy

FIXTURE = Path(__file__).resolve().parents[3] / "shared" / "fixtures" / "lerobot" / "processor" / "dev"
needs_fixture = pytest.mark.skipif(
    not FIXTURE.is_dir(), reason=f"LeRobot processor fixture not present at {FIXTURE} (../shared from the repo root)")
STATE_FILES = ("policy_preprocessor_step_3_normalizer_processor.safetensors",
               "policy_postprocessor_step_0_unnormalizer_processor.safetensors")


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if not FIXTURE.is_dir():
        pytest.skip(f"LeRobot processor fixture not present at {FIXTURE}")
    return save_lerobot_checkpoint(load_act_policy(FIXTURE), tmp_path_factory.mktemp("export") / "lerobot")


@needs_fixture
def test_export_writes_exactly_the_fixture_files_except_reference_outputs(exported: Path) -> None:
    expected = {p.name for p in FIXTURE.iterdir()} - {"reference.json", "reference.safetensors"}
    assert {p.name for p in exported.iterdir()} == expected


@needs_fixture
@pytest.mark.parametrize("name", ["config.json", "policy_preprocessor.json", "policy_postprocessor.json"])
def test_export_json_equals_lerobots_field_by_field_and_in_order(exported: Path, name: str) -> None:
    ours, theirs = json.loads((exported / name).read_text()), json.loads((FIXTURE / name).read_text())
    assert ours == theirs
    assert list(ours) == list(theirs)  # LeRobot's key order, for a reader diffing the two


@needs_fixture
def test_export_weights_are_the_fixtures_float32_tensors_bit_for_bit(exported: Path) -> None:
    ours, theirs = load_file(str(exported / "model.safetensors")), load_file(str(FIXTURE / "model.safetensors"))
    assert sorted(ours) == sorted(theirs)
    for key, tensor in theirs.items():
        assert ours[key].dtype == torch.float32 and torch.equal(ours[key], tensor), key


@needs_fixture
@pytest.mark.parametrize("name", STATE_FILES)
def test_export_state_files_hold_the_fixtures_mean_and_std(exported: Path, name: str) -> None:
    ours, theirs = load_file(str(exported / name)), load_file(str(FIXTURE / name))
    # min/max are not in our checkpoints and MEAN_STD does not read them
    assert sorted(ours) == sorted(k for k in theirs if k.rsplit(".", 1)[1] in ("mean", "std"))
    for key, tensor in ours.items():
        assert tensor.dtype == torch.float32 and torch.equal(tensor, theirs[key]), key
    with safe_open(str(exported / name), "pt") as handle:
        assert handle.metadata() is None  # as LeRobot writes them


@needs_fixture
def test_export_reads_back_to_the_same_chunk_exactly(exported: Path) -> None:
    reference = load_file(str(FIXTURE / "reference.safetensors"))
    batch = {key: reference[f"input.{key}"] for key in ("observation.state", "observation.images.top")}
    chunk = load_act_policy(exported).predict_action_chunk(batch)
    assert torch.equal(chunk, load_act_policy(FIXTURE).predict_action_chunk(batch))
    torch.testing.assert_close(chunk, reference["eval.action_chunk.unnormalized"], atol=1e-5, rtol=0)


def test_export_of_a_float16_checkpoint_writes_float32_and_reads_back_the_same_policy(
        tmp_path: Path, make_config, stats, make_batch) -> None:  # type: ignore[no-untyped-def]
    torch.manual_seed(0)
    config = make_config(n_decoder_layers=2, temporal_ensemble_coeff=0.01, n_action_steps=1)
    ours = tmp_path / "ours"
    save_checkpoint(ACTPolicy(config, stats), ours, weights_dtype="float16")
    assert main(["export", str(ours), "--lerobot", str(tmp_path / "lerobot")]) == 0
    weights = load_file(str(tmp_path / "lerobot" / "model.safetensors"))
    assert {t.dtype for t in weights.values()} == {torch.float32}
    source, back = load_act_policy(ours), load_act_policy(tmp_path / "lerobot")
    for key, tensor in source.model.state_dict().items():
        assert torch.equal(back.model.state_dict()[key], tensor), key
    for feature, values in source.stats.items():
        for stat, tensor in values.items():
            assert torch.equal(back.stats[feature][stat], tensor), f"{feature}.{stat}"
    shape_fields = ("image_size", "chunk_size", "n_action_steps", "dim_model", "n_heads", "dim_feedforward",
                    "n_encoder_layers", "n_decoder_layers", "n_vae_encoder_layers", "latent_dim",
                    "temporal_ensemble_coeff", "kl_weight", "dropout")
    assert {f: getattr(back.config, f) for f in shape_fields} == {f: getattr(source.config, f) for f in shape_fields}
    batch = make_batch(config, batch=1)
    assert torch.equal(back.predict_action_chunk(batch), source.predict_action_chunk(batch))


def test_export_refuses_an_existing_output_folder(tmp_path: Path, make_config, stats) -> None:  # type: ignore[no-untyped-def]
    policy = ACTPolicy(make_config(), stats)
    (tmp_path / "out").mkdir()
    with pytest.raises(CheckpointError, match="exists already, not overwriting"):
        save_lerobot_checkpoint(policy, tmp_path / "out")
    assert list((tmp_path / "out").iterdir()) == []
