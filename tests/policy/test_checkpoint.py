"""Our checkpoint format: round trip, refusal of malformed or mismatched checkpoints."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file, save_file

from acorn.errors import CheckpointError
from acorn.policy.checkpoint import load_act_policy, load_checkpoint, load_policy, save_checkpoint
from acorn.policy.modeling_act import ACTPolicy


@pytest.fixture()
def saved(tmp_path: Path, make_config, stats) -> tuple[ACTPolicy, Path]:  # type: ignore[no-untyped-def]
    torch.manual_seed(0)
    policy = ACTPolicy(make_config(), stats)
    return policy, save_checkpoint(policy, tmp_path / "ckpt")


def test_round_trip_reproduces_the_chunk(saved: tuple[ACTPolicy, Path], make_batch) -> None:  # type: ignore[no-untyped-def]
    policy, folder = saved
    batch = make_batch(policy.config)
    loaded = load_checkpoint(folder)
    assert loaded.config == policy.config
    torch.testing.assert_close(loaded.predict_action_chunk(batch), policy.predict_action_chunk(batch), atol=0, rtol=0)


def test_saved_weights_use_lerobot_model_names(saved: tuple[ACTPolicy, Path]) -> None:
    _, folder = saved
    keys = load_file(str(folder / "model.safetensors"))
    assert all(k.startswith("model.") for k in keys) and "model.action_head.weight" in keys


def test_save_refuses_to_overwrite(saved: tuple[ACTPolicy, Path]) -> None:
    policy, folder = saved
    with pytest.raises(CheckpointError, match="not overwriting"):
        save_checkpoint(policy, folder)


def test_missing_folder_gives_clear_error(tmp_path: Path) -> None:
    with pytest.raises(CheckpointError, match="does not exist"):
        load_act_policy(tmp_path / "nothing")


def test_truncated_weights_file_gives_clear_error(saved: tuple[ACTPolicy, Path]) -> None:
    _, folder = saved
    data = (folder / "model.safetensors").read_bytes()
    (folder / "model.safetensors").write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match="not a readable safetensors file"):
        load_checkpoint(folder)


def test_config_not_matching_weights_gives_clear_error(saved: tuple[ACTPolicy, Path]) -> None:
    _, folder = saved
    header = json.loads((folder / "config.json").read_text())
    header["config"]["dim_model"] = 64
    (folder / "config.json").write_text(json.dumps(header))
    with pytest.raises(CheckpointError, match="has shape"):
        load_checkpoint(folder)


def test_missing_tensor_gives_clear_error(saved: tuple[ACTPolicy, Path]) -> None:
    _, folder = saved
    tensors = load_file(str(folder / "model.safetensors"))
    del tensors["model.action_head.weight"]
    save_file(tensors, str(folder / "model.safetensors"))
    with pytest.raises(CheckpointError, match="1 missing tensors"):
        load_checkpoint(folder)


def test_invalid_config_value_gives_clear_error(saved: tuple[ACTPolicy, Path]) -> None:
    _, folder = saved
    header = json.loads((folder / "config.json").read_text())
    header["config"]["objective"] = "magic"
    (folder / "config.json").write_text(json.dumps(header))
    with pytest.raises(CheckpointError, match="objective must be"):
        load_checkpoint(folder)


def test_missing_statistic_gives_clear_error(saved: tuple[ACTPolicy, Path]) -> None:
    _, folder = saved
    stats = load_file(str(folder / "stats.safetensors"))
    del stats["action.std"]
    save_file(stats, str(folder / "stats.safetensors"))
    with pytest.raises(CheckpointError, match="action.std"):
        load_checkpoint(folder)


def test_wrong_format_tag_gives_clear_error(saved: tuple[ACTPolicy, Path]) -> None:
    _, folder = saved
    (folder / "config.json").write_text(json.dumps({"format": "other"}))
    with pytest.raises(CheckpointError, match="not an acorn-act checkpoint"):
        load_checkpoint(folder)


def test_load_policy_wraps_checkpoint_for_deployment(saved: tuple[ACTPolicy, Path]) -> None:
    _, folder = saved
    runtime = load_policy(folder)
    assert runtime.config.chunk_size == 8 and hasattr(runtime, "select_action")


def test_read_act_config_reads_ours_and_lerobots_without_loading_weights(saved: tuple[ACTPolicy, Path]) -> None:
    from acorn.policy.config_files import read_act_config

    policy, folder = saved
    (folder / "model.safetensors").write_bytes(b"")  # the weights are not read
    assert read_act_config(folder) == policy.config
    lerobot = Path(__file__).resolve().parents[3] / "shared" / "fixtures" / "lerobot" / "legacy" / "dev"
    if lerobot.is_dir():
        assert read_act_config(lerobot).n_action_steps == json.loads((lerobot / "config.json").read_text())["n_action_steps"]


@pytest.mark.parametrize(
    ("content", "match"),
    [("{not json", "not valid JSON"), ("[1, 2]", "JSON list, expected an object"), ('{"a": 1}', "neither an acorn-act")],
)
def test_read_act_config_names_what_is_wrong(tmp_path: Path, content: str, match: str) -> None:
    from acorn.policy.config_files import read_act_config

    (tmp_path / "config.json").write_text(content)
    with pytest.raises(CheckpointError, match=match):
        read_act_config(tmp_path)
    with pytest.raises(CheckpointError, match="no readable config.json"):
        read_act_config(tmp_path / "missing")


def test_a_checkpoint_config_without_image_size_is_refused_naming_the_field(saved: tuple[ACTPolicy, Path]) -> None:
    from acorn.policy.config_files import read_act_config

    _, folder = saved
    values = json.loads((folder / "config.json").read_text())
    del values["config"]["image_size"]
    (folder / "config.json").write_text(json.dumps(values))
    with pytest.raises(CheckpointError, match=r"invalid config \(ACTConfig fields missing: \['image_size'\]"):
        read_act_config(folder)
    with pytest.raises(CheckpointError, match=r"missing: \['image_size'\]"):
        load_checkpoint(folder)


def test_a_version_1_config_gets_the_measurement_switches_it_was_trained_with(saved: tuple[ACTPolicy, Path]) -> None:
    from acorn.policy.config_files import FIELDS_ADDED_AFTER_VERSION_1, read_act_config

    _, folder = saved
    header = json.loads((folder / "config.json").read_text())
    assert header["version"] == 2
    for name in FIELDS_ADDED_AFTER_VERSION_1:
        del header["config"][name]
    header["version"] = 1
    (folder / "config.json").write_text(json.dumps(header))
    config = load_checkpoint(folder).config
    assert (config.use_contrastive, config.negative_space, config.negative_eta, config.contrastive_distance,
            config.contrastive_average) == (True, "raw", "per_dimension", "step", "steps")
    assert read_act_config(folder) == config


def test_a_version_2_config_without_a_measurement_switch_is_refused(saved: tuple[ACTPolicy, Path]) -> None:
    _, folder = saved
    header = json.loads((folder / "config.json").read_text())
    del header["config"]["negative_space"]
    (folder / "config.json").write_text(json.dumps(header))
    with pytest.raises(CheckpointError, match="missing: \\['negative_space'\\]"):
        load_checkpoint(folder)


def test_an_unknown_checkpoint_version_is_refused(saved: tuple[ACTPolicy, Path]) -> None:
    _, folder = saved
    header = json.loads((folder / "config.json").read_text())
    header["version"] = 3
    (folder / "config.json").write_text(json.dumps(header))
    with pytest.raises(CheckpointError, match="version 3; this build reads 1 and 2"):
        load_checkpoint(folder)
