"""Reading a checkpoint folder's ``config.json`` without torch (ours or LeRobot's).

The loaders (:mod:`acorn.policy.checkpoint`, :mod:`acorn.policy.lerobot`) and the launcher (which
only needs a checkpoint's chunking to decide which camera frames to render) share these.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from acorn.errors import CheckpointError, ConfigError
from acorn.policy.configuration_act import ACTConfig

CONFIG_FILE = "config.json"
MODEL_FILE = "model.safetensors"
#: Our own checkpoints keep the normalisation statistics apart (LeRobot's legacy format has them
#: in the model file, its processor format in processor files).
STATS_FILE = "stats.safetensors"
#: ``format`` of our own checkpoints' config.json.
ACORN_FORMAT = "acorn-act"
#: The version this build writes. Version 2 added the switches of the objective's measurement
#: (``docs/results/acorn_measurement``); a version-1 config was trained with exactly the values
#: below (the only behaviour version 1 had), so they are filled in when it is read, and nothing
#: else ever is.
ACORN_VERSION = 2
FIELDS_ADDED_AFTER_VERSION_1: dict[str, Any] = {
    "use_contrastive": True, "negative_space": "raw", "negative_eta": "per_dimension",
    "contrastive_distance": "step", "contrastive_average": "steps",
}


def read_config_json(folder: str | Path) -> dict[str, Any]:
    """The parsed ``config.json`` of the checkpoint folder ``folder`` (a JSON object).

    Raises:
        CheckpointError: the file is missing or unreadable, not JSON, or not a JSON object.
    """
    path = Path(folder) / CONFIG_FILE
    try:
        values = json.loads(path.read_text())
    except OSError as error:
        raise CheckpointError(f"{Path(folder)} is not a checkpoint folder: no readable {CONFIG_FILE} ({error})") from error
    except ValueError as error:
        raise CheckpointError(f"{path} is not valid JSON ({error})") from error
    if not isinstance(values, dict):
        raise CheckpointError(f"{path} holds a JSON {type(values).__name__}, expected an object")
    return values


def acorn_config_fields(header: dict[str, Any], where: str | Path) -> dict[str, Any]:
    """The ACTConfig fields of our checkpoint ``header`` (its parsed config.json), version checked.

    Raises:
        CheckpointError: an unknown version, or no ``config`` object.
    """
    version = header.get("version")
    if version not in (1, ACORN_VERSION):
        raise CheckpointError(f"{where} has checkpoint version {version!r}; this build reads 1 and {ACORN_VERSION}")
    fields = header.get("config")
    if not isinstance(fields, dict):
        raise CheckpointError(f"{where} has no 'config' object")
    return {**FIELDS_ADDED_AFTER_VERSION_1, **fields} if version == 1 else dict(fields)


def checkpoint_task(folder: str | Path) -> str:
    """The ALOHA task the checkpoint in ``folder`` was trained on: the one its training dataset
    named (``acorn train`` records it in config.json's metadata); LeRobot's checkpoints and ours
    from before the insertion task: the default (the only task there was)."""
    from acorn.task import DEFAULT_TASK

    metadata = read_config_json(folder).get("metadata")
    task = metadata.get("task") if isinstance(metadata, dict) else None
    return task if isinstance(task, str) else DEFAULT_TASK


def check_policy_task(policy: str, task: str) -> None:
    """Refuse to run a checkpoint trained on one task in the scene of another.

    A folder whose config.json cannot be read passes here; the checkpoint checks refuse it with
    their own message.

    Raises:
        ConfigError: naming both tasks and what to give instead.
    """
    try:
        made_for = checkpoint_task(policy)
    except CheckpointError:
        return
    if made_for != task:
        raise ConfigError(
            f"checkpoint {policy} was trained on task {made_for}, but this run is {task}; give --task {made_for} "
            f"or a checkpoint trained on {task} data"
        )


def is_lerobot_config(values: dict[str, Any]) -> bool:
    """True for a LeRobot policy config (it has ``"type"`` and ``"input_features"``)."""
    return "type" in values and "input_features" in values


def read_act_config(folder: str | Path) -> ACTConfig:
    """The :class:`ACTConfig` of a checkpoint folder, ours or LeRobot's, without loading weights.

    Raises:
        CheckpointError: no readable config, or one that is neither format.
    """
    values = read_config_json(folder)
    try:
        if is_lerobot_config(values):
            return ACTConfig.from_lerobot_json(values)
        if values.get("format") == ACORN_FORMAT:
            return ACTConfig.from_dict(acorn_config_fields(values, Path(folder) / CONFIG_FILE))
    except (ConfigError, TypeError) as error:
        raise CheckpointError(f"{Path(folder) / CONFIG_FILE}: invalid config ({error})") from error
    raise CheckpointError(
        f"{Path(folder) / CONFIG_FILE} is neither an {ACORN_FORMAT} checkpoint config nor a LeRobot policy config"
    )


def check_checkpoint(folder: str | Path) -> ACTConfig:
    """A checkpoint's config, once it is known to load: a valid config and its weight files.

    What the launcher asks before it starts any node, without torch.

    Raises:
        CheckpointError: the config is unreadable or invalid, or a weight file is missing.
    """
    config = read_act_config(folder)
    needed = [MODEL_FILE] if is_lerobot_config(read_config_json(folder)) else [MODEL_FILE, STATS_FILE]
    missing = [name for name in needed if not (Path(folder) / name).is_file()]
    if missing:
        raise CheckpointError(f"checkpoint {folder} lacks {', '.join(missing)}; give a complete checkpoint folder")
    return config
