"""Write an :class:`ACTPolicy` as a LeRobot 0.4 ACT checkpoint (processor format).

The folder is what LeRobot's ``ACTPolicy.save_pretrained`` plus the pre- and postprocessor's
``save_pretrained`` write (``../shared/fixtures/lerobot/processor``), so that
``ACTPolicy.from_pretrained(OUT)`` and ``make_pre_post_processors(config, pretrained_path=OUT)``
load it::

    config.json                 LeRobot ACTConfig, "type": "act" (ACTConfig.to_lerobot_json)
    model.safetensors           the model.* weights, float32 (ours already use LeRobot's names)
    policy_preprocessor.json    rename -> to_batch -> device (cpu) -> normalizer (MEAN_STD)
    policy_preprocessor_step_3_normalizer_processor.safetensors     <feature>.{mean,std}
    policy_postprocessor.json   unnormalizer (action) -> device (cpu)
    policy_postprocessor_step_0_unnormalizer_processor.safetensors  <feature>.{mean,std}

The state files hold mean and std only: our checkpoints carry no min/max, MEAN_STD does not use
them, and LeRobot's own ``migrate_policy_normalization`` writes the same two for the same reason.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import torch
from safetensors.torch import save_file

from acorn.errors import CheckpointError
from acorn.policy.config_files import CONFIG_FILE
from acorn.policy.configuration_act import ACTION_KEY, LEROBOT_NORMALIZATION_MAPPING
from acorn.policy.lerobot import MODEL_FILE
from acorn.policy.modeling_act import NORM_EPS, ACTPolicy
from acorn.staging import new_folder

PREPROCESSOR_FILE = "policy_preprocessor.json"
POSTPROCESSOR_FILE = "policy_postprocessor.json"
NORMALIZER_STATE_FILE = "policy_preprocessor_step_3_normalizer_processor.safetensors"
UNNORMALIZER_STATE_FILE = "policy_postprocessor_step_0_unnormalizer_processor.safetensors"
_DEVICE_STEP = {"registry_name": "device_processor", "config": {"device": "cpu", "float_dtype": None}}


def _normalizer_config(features: dict[str, Any]) -> dict[str, Any]:
    return {"eps": NORM_EPS, "features": features, "norm_map": dict(LEROBOT_NORMALIZATION_MAPPING)}


def processor_files(config: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The two processor JSON files (file name -> content) for a LeRobot ACT ``config.json``."""
    features = {**config["input_features"], **config["output_features"]}
    preprocessor = {
        "name": "policy_preprocessor",
        "steps": [
            {"registry_name": "rename_observations_processor", "config": {"rename_map": {}}},
            {"registry_name": "to_batch_processor", "config": {}},
            _DEVICE_STEP,
            {"registry_name": "normalizer_processor", "config": _normalizer_config(features),
             "state_file": NORMALIZER_STATE_FILE},
        ],
    }
    postprocessor = {
        "name": "policy_postprocessor",
        "steps": [
            {"registry_name": "unnormalizer_processor",
             "config": _normalizer_config({ACTION_KEY: config["output_features"][ACTION_KEY]}),
             "state_file": UNNORMALIZER_STATE_FILE},
            _DEVICE_STEP,
        ],
    }
    return {PREPROCESSOR_FILE: preprocessor, POSTPROCESSOR_FILE: postprocessor}


def save_lerobot_checkpoint(policy: ACTPolicy, folder: str | Path) -> Path:
    """Write ``policy`` to the new folder ``folder`` in LeRobot 0.4's processor format.

    Weights are written in float32 whatever dtype they were loaded from (LeRobot loads them
    as stored). The folder is assembled beside ``folder`` and renamed into place, so an
    interrupted export leaves nothing at ``folder``.

    Raises:
        CheckpointError: ``folder`` exists already.
    """
    config = policy.config.to_lerobot_json()
    weights = {f"model.{k}": v.detach().cpu().to(torch.float32).contiguous()
               for k, v in policy.model.state_dict().items()}
    stats = {f"{feature}.{stat}": tensor.detach().cpu().to(torch.float32).contiguous()
             for feature, values in policy.stats.items() for stat, tensor in values.items()}
    target = Path(folder)
    with new_folder(target, CheckpointError) as staging:
        (staging / CONFIG_FILE).write_text(json.dumps(config, indent=4))
        save_file(weights, str(staging / MODEL_FILE))
        for name, content in processor_files(config).items():
            (staging / name).write_text(json.dumps(content, indent=2))
        for name in (NORMALIZER_STATE_FILE, UNNORMALIZER_STATE_FILE):
            save_file(stats, str(staging / name))
    return target
