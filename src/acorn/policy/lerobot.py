"""Load LeRobot ACT checkpoints from a local folder, without LeRobot and without unpickling.

Two formats:

* legacy (lerobot <= 0.3): ``config.json`` + ``model.safetensors`` holding the ``model.*``
  weights and the statistics as buffers ``normalize_inputs.buffer_<feature>.{mean,std}``,
  ``normalize_targets.buffer_action.*``, ``unnormalize_outputs.buffer_action.*`` (feature
  names with '.' replaced by '_').
* processor (lerobot >= 0.4): ``model.safetensors`` holds only ``model.*``; the statistics are
  in ``policy_preprocessor_step_*_normalizer_processor.safetensors`` (flat keys
  ``<feature>.<stat>``) and the action statistics also in
  ``policy_postprocessor_step_*_unnormalizer_processor.safetensors``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file

from acorn.errors import CheckpointError, ConfigError
from acorn.policy.config_files import CONFIG_FILE, is_lerobot_config, read_config_json
from acorn.policy.configuration_act import ACTION_KEY, IMAGE_KEY, STATE_KEY, ACTConfig
from acorn.policy.modeling_act import ACTPolicy

MODEL_FILE = "model.safetensors"
_FEATURES = (STATE_KEY, IMAGE_KEY, ACTION_KEY)


def is_lerobot_checkpoint(path: Path) -> bool:
    """True when ``path/config.json`` is a LeRobot policy config (it has ``"type"``)."""
    try:
        return is_lerobot_config(read_config_json(path))
    except CheckpointError:
        return False


def _read_safetensors(path: Path) -> dict[str, torch.Tensor]:
    try:
        return load_file(str(path))
    except (SafetensorError, OSError, ValueError) as error:
        raise CheckpointError(f"{path} is not a readable safetensors file ({error})") from error


def _stats_from_legacy(tensors: dict[str, torch.Tensor]) -> dict[str, dict[str, torch.Tensor]]:
    stats: dict[str, dict[str, torch.Tensor]] = {}
    sources = {
        STATE_KEY: "normalize_inputs",
        IMAGE_KEY: "normalize_inputs",
        ACTION_KEY: "unnormalize_outputs",
    }
    for feature, module in sources.items():
        prefix = f"{module}.buffer_{feature.replace('.', '_')}"
        try:
            stats[feature] = {s: tensors[f"{prefix}.{s}"] for s in ("mean", "std")}
        except KeyError as error:
            raise CheckpointError(f"legacy LeRobot checkpoint lacks the statistic {error.args[0]}") from error
    target = f"normalize_targets.buffer_{ACTION_KEY}"
    for s in ("mean", "std"):
        key = f"{target}.{s}"
        if key in tensors and not torch.equal(tensors[key], stats[ACTION_KEY][s]):
            raise CheckpointError(f"{key} differs from unnormalize_outputs' action {s}: the checkpoint is inconsistent")
    return stats


def _stats_from_processor(folder: Path) -> dict[str, dict[str, torch.Tensor]]:
    pre = sorted(folder.glob("policy_preprocessor_step_*_normalizer_processor.safetensors"))
    post = sorted(folder.glob("policy_postprocessor_step_*_unnormalizer_processor.safetensors"))
    if len(pre) != 1:
        raise CheckpointError(
            f"{folder}: expected one policy_preprocessor_step_*_normalizer_processor.safetensors, found {len(pre)}; "
            "a LeRobot checkpoint needs its statistics (legacy buffers or processor files)"
        )
    inputs = _read_safetensors(pre[0])
    outputs = _read_safetensors(post[0]) if len(post) == 1 else inputs
    stats: dict[str, dict[str, torch.Tensor]] = {}
    for feature in _FEATURES:
        source = outputs if feature == ACTION_KEY else inputs
        try:
            stats[feature] = {s: source[f"{feature}.{s}"] for s in ("mean", "std")}
        except KeyError as error:
            raise CheckpointError(f"{folder}: processor statistics lack {error.args[0]}") from error
    return stats


def load_lerobot_policy(folder: str | Path, **config_overrides: Any) -> ACTPolicy:
    """Build an :class:`ACTPolicy` from a LeRobot ACT checkpoint folder (either format).

    ``config_overrides`` replace config fields (e.g. ``objective="acorn"`` to fine-tune a
    LeRobot ACT with ACORN). Raises :class:`CheckpointError` for a missing file, a wrong
    config, missing statistics or weights that do not fit the config.
    """
    path = Path(folder)
    values = read_config_json(path)
    try:
        config = ACTConfig.from_lerobot_json(values)
        if config_overrides:
            config = ACTConfig.from_dict({**config.to_dict(), **config_overrides})
    except ConfigError as error:
        raise CheckpointError(f"{path / CONFIG_FILE}: {error}") from error
    tensors = _read_safetensors(path / MODEL_FILE)
    if any(key.startswith("normalize_inputs.") for key in tensors):
        stats = _stats_from_legacy(tensors)
    else:
        stats = _stats_from_processor(path)
    weights = {key[len("model."):]: value for key, value in tensors.items() if key.startswith("model.")}
    policy = ACTPolicy(config, stats)  # type: ignore[arg-type]  # tensor statistics are accepted
    load_model_weights(policy, weights, source=str(path / MODEL_FILE))
    return policy


def load_model_weights(policy: ACTPolicy, weights: dict[str, torch.Tensor], *, source: str) -> None:
    """Strictly load ``weights`` (keys without the ``model.`` prefix) into ``policy.model``."""
    expected = policy.model.state_dict()
    missing = sorted(set(expected) - set(weights))
    unexpected = sorted(set(weights) - set(expected))
    if missing or unexpected:
        raise CheckpointError(
            f"{source} does not match the config: {len(missing)} missing tensors "
            f"(e.g. {missing[:3]}), {len(unexpected)} unexpected (e.g. {unexpected[:3]})"
        )
    for key, value in weights.items():
        if tuple(value.shape) != tuple(expected[key].shape):
            raise CheckpointError(
                f"{source}: tensor model.{key} has shape {tuple(value.shape)}, the config needs "
                f"{tuple(expected[key].shape)}"
            )
    policy.model.load_state_dict(weights, strict=True)
