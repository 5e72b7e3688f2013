"""Our checkpoint format: a folder of safetensors and JSON; loading never unpickles anything.

Layout of a checkpoint folder::

    config.json        {"format": "acorn-act", "version": 2, "config": {ACTConfig fields}}
                       (version 1 lacks the objective-measurement switches: see config_files)
    model.safetensors  the ACT weights under LeRobot's names (``model.*``), float32
    stats.safetensors  MEAN_STD statistics, flat keys ``<feature>.<stat>`` as LeRobot's
                       processor files (``observation.state.mean`` ...; image stats (3, 1, 1))

:func:`load_policy` accepts such a folder, a LeRobot ACT folder (legacy or processor format)
or ``"expert"``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from acorn.errors import CheckpointError, ConfigError
from acorn.policy.config_files import ACORN_FORMAT as FORMAT
from acorn.policy.config_files import ACORN_VERSION as VERSION
from acorn.policy.config_files import CONFIG_FILE, MODEL_FILE, STATS_FILE, acorn_config_fields, read_config_json
from acorn.policy.configuration_act import ACTION_KEY, IMAGE_KEY, STATE_KEY, ACTConfig
from acorn.policy.modeling_act import ACTPolicy


def save_checkpoint(policy: ACTPolicy, folder: str | Path, *, metadata: dict[str, Any] | None = None,
                    overwrite: bool = False, weights_dtype: str = "float32") -> Path:
    """Write ``policy`` to ``folder`` (created); refuses to overwrite unless ``overwrite``.

    ``metadata`` (JSON-ready) is stored beside the config, e.g. the training step and command.
    ``weights_dtype`` "float16" halves the file (a ResNet18 alone is 45 MB in float32) for
    shipping; loading casts back to float32, so outputs move by float16 rounding (~1e-3
    relative). Statistics always stay float32.
    Files are written under temporary names and renamed, so an interrupted save leaves either
    the old checkpoint or none.
    """
    path = Path(folder)
    if (path / CONFIG_FILE).exists() and not overwrite:
        raise CheckpointError(f"{path} holds a checkpoint already, not overwriting.")
    path.mkdir(parents=True, exist_ok=True)
    if weights_dtype not in ("float32", "float16"):
        raise CheckpointError(f"weights_dtype must be float32 or float16, got {weights_dtype!r}")
    dtype = torch.float16 if weights_dtype == "float16" else torch.float32
    weights = {f"model.{k}": v.detach().cpu().to(dtype).contiguous() for k, v in policy.model.state_dict().items()}
    stats = {f"{feature}.{stat}": t.detach().cpu().contiguous()
             for feature, values in policy.stats.items() for stat, t in values.items()}
    header = {"format": FORMAT, "version": VERSION, "config": policy.config.to_dict(), "weights_dtype": weights_dtype,
              "metadata": metadata or {}}
    save_file(weights, str(path / (MODEL_FILE + ".tmp")), metadata={"format": FORMAT})
    save_file(stats, str(path / (STATS_FILE + ".tmp")), metadata={"format": FORMAT})
    (path / (CONFIG_FILE + ".tmp")).write_text(json.dumps(header, indent=2, sort_keys=True))
    for name in (MODEL_FILE, STATS_FILE, CONFIG_FILE):  # config last: its presence marks completeness
        (path / (name + ".tmp")).replace(path / name)
    return path


def read_header(folder: str | Path) -> dict[str, Any]:
    """The parsed ``config.json`` of one of our checkpoints (checked format and version)."""
    path = Path(folder)
    header = read_config_json(path)
    if header.get("format") != FORMAT:
        raise CheckpointError(f"{path / CONFIG_FILE} is not an {FORMAT} checkpoint config (format "
                              f"{header.get('format')!r})")
    acorn_config_fields(header, path / CONFIG_FILE)  # checks the version
    return header


def is_acorn_checkpoint(folder: str | Path) -> bool:
    try:
        read_header(folder)
    except CheckpointError:
        return False
    return True


def _load_tensors(path: Path) -> dict[str, torch.Tensor]:
    try:
        return load_file(str(path))
    except FileNotFoundError as error:
        raise CheckpointError(f"checkpoint file {path} is missing") from error
    except (SafetensorError, OSError, ValueError) as error:
        raise CheckpointError(f"{path} is not a readable safetensors file ({error})") from error


def load_checkpoint(folder: str | Path, **config_overrides: Any) -> ACTPolicy:
    """Load one of our checkpoints as an :class:`ACTPolicy` (eval mode).

    ``config_overrides`` replace config fields that do not change the weights' shapes (e.g.
    ``objective``, ``temporal_ensemble_coeff``, ``n_action_steps``).
    """
    from acorn.policy.lerobot import load_model_weights

    path = Path(folder)
    header = read_header(path)
    try:
        config = ACTConfig.from_dict({**acorn_config_fields(header, path / CONFIG_FILE), **config_overrides})
    except (ConfigError, TypeError, KeyError) as error:
        raise CheckpointError(f"{path / CONFIG_FILE}: invalid config ({error})") from error
    tensors = _load_tensors(path / MODEL_FILE)
    flat = _load_tensors(path / STATS_FILE)
    stats: dict[str, dict[str, object]] = {}
    for feature in (STATE_KEY, IMAGE_KEY, ACTION_KEY):
        try:
            stats[feature] = {s: flat[f"{feature}.{s}"] for s in ("mean", "std")}
        except KeyError as error:
            raise CheckpointError(f"{path / STATS_FILE} lacks the statistic {error.args[0]}") from error
    bad = [k for k in tensors if not k.startswith("model.")]
    if bad:
        raise CheckpointError(f"{path / MODEL_FILE} holds tensors outside model.*: {bad[:3]}")
    policy = ACTPolicy(config, stats)
    load_model_weights(policy, {k[len("model."):]: v for k, v in tensors.items()}, source=str(path / MODEL_FILE))
    policy.eval()
    return policy


def load_act_policy(folder: str | Path, **config_overrides: Any) -> ACTPolicy:
    """Load an ACT from our format or LeRobot's (either), as an :class:`ACTPolicy`."""
    from acorn.policy.lerobot import is_lerobot_checkpoint, load_lerobot_policy

    path = Path(folder)
    if not path.is_dir():
        raise CheckpointError(f"checkpoint folder {path} does not exist (give a folder holding config.json "
                              "and model.safetensors, or 'expert')")
    if is_lerobot_checkpoint(path):
        policy = load_lerobot_policy(path, **config_overrides)
        policy.eval()
        return policy
    return load_checkpoint(path, **config_overrides)


def load_policy(spec: str | Path, **config_overrides: Any) -> Any:
    """The deployable policy named by ``spec``.

    ``"expert"``: the scripted expert (:class:`acorn.expert.ExpertPolicy`); otherwise a
    checkpoint folder (ours or LeRobot's) wrapped in :class:`acorn.policy.runtime.ACTRuntime`.
    Both offer ``reset()``, ``select_action(observation)`` and ``predict_action_chunk``.
    """
    if str(spec) == "expert":
        try:
            from acorn.expert import ExpertPolicy
        except ImportError as error:
            raise CheckpointError(f"the scripted expert is not available in this build ({error})") from error
        return ExpertPolicy()
    from acorn.policy.runtime import ACTRuntime

    return ACTRuntime(load_act_policy(spec, **config_overrides))
