"""Our checkpoint format: a folder of safetensors and JSON; loading never unpickles anything.

Layout of a checkpoint folder::

    config.json        {"format": "acorn-act", "version": 2, "config": {ACTConfig fields},
                        "sha256": {"model.safetensors": hex digest, "stats.safetensors": ...}}
                       (version 1 lacks the objective-measurement switches: see config_files;
                       checkpoints saved before the hashes were recorded lack ``sha256``)
    model.safetensors  the ACT weights under LeRobot's names (``model.*``), float32
    stats.safetensors  MEAN_STD statistics, flat keys ``<feature>.<stat>`` as LeRobot's
                       processor files (``observation.state.mean`` ...; image stats (3, 1, 1))

:func:`load_policy` accepts such a folder, a LeRobot ACT folder (legacy or processor format)
or ``"expert"``.

Loading checks what a damaged file would otherwise turn into NaN actions at run time: the files'
SHA-256 against the digests recorded at save time (when there are any), then every floating
tensor of the weights for NaN/Inf (always, hashes or not; :class:`ACTPolicy` checks the
statistics).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load, save

from acorn.errors import CheckpointError, ConfigError
from acorn.policy.config_files import ACORN_FORMAT as FORMAT
from acorn.policy.config_files import ACORN_VERSION as VERSION
from acorn.policy.config_files import CONFIG_FILE, MODEL_FILE, STATS_FILE, acorn_config_fields, read_config_json
from acorn.policy.configuration_act import ACTION_KEY, IMAGE_KEY, STATE_KEY, ACTConfig
from acorn.policy.modeling_act import ACTPolicy

#: The key of ``config.json`` that maps each safetensors file's name to its SHA-256 (hex).
HASHES_KEY = "sha256"


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def save_checkpoint(policy: ACTPolicy, folder: str | Path, *, metadata: dict[str, Any] | None = None,
                    overwrite: bool = False, weights_dtype: str = "float32") -> Path:
    """Write ``policy`` to ``folder`` (created); refuses to overwrite unless ``overwrite``.

    ``metadata`` (JSON-ready) is stored beside the config, e.g. the training step and command.
    ``weights_dtype`` "float16" halves the file (a ResNet18 alone is 45 MB in float32) for
    shipping; loading casts back to float32, so outputs move by float16 rounding (~1e-3
    relative). Statistics always stay float32.
    Files are written under temporary names and renamed, so an interrupted save leaves either
    the old checkpoint or none. The SHA-256 of each safetensors file goes into ``config.json``
    (``sha256``), so that a file damaged after the save is refused at load.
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
    contents = {MODEL_FILE: save(weights, metadata={"format": FORMAT}), STATS_FILE: save(stats, metadata={"format": FORMAT})}
    header = {"format": FORMAT, "version": VERSION, "config": policy.config.to_dict(), "weights_dtype": weights_dtype,
              "metadata": metadata or {}, HASHES_KEY: {name: _sha256(data) for name, data in contents.items()}}
    for name, data in contents.items():
        (path / (name + ".tmp")).write_bytes(data)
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


def _load_tensors(path: Path) -> tuple[dict[str, torch.Tensor], bytes]:
    """The tensors of the safetensors file ``path`` and its bytes (what its hash is checked on)."""
    try:
        data = path.read_bytes()
    except FileNotFoundError as error:
        raise CheckpointError(f"checkpoint file {path} is missing") from error
    except OSError as error:
        raise CheckpointError(f"{path} is not a readable safetensors file ({error})") from error
    try:
        return load(data), data
    except (SafetensorError, ValueError) as error:
        raise CheckpointError(f"{path} is not a readable safetensors file ({error})") from error


def check_hashes(folder: Path, header: Mapping[str, Any], contents: Mapping[str, bytes]) -> None:
    """Compare each file's bytes in ``contents`` (by name) with the SHA-256 ``header`` recorded at save.

    A checkpoint saved before the hashes were recorded has none and is not checked; a file the
    record does not list is not checked either.

    Raises:
        CheckpointError: a file's content differs from its recorded hash (corrupted on disk or in
            a copy, or edited), or the record is malformed.
    """
    recorded = header.get(HASHES_KEY)
    if recorded is None:
        return
    if not isinstance(recorded, dict) or not all(isinstance(v, str) for v in recorded.values()):
        raise CheckpointError(f"{folder / CONFIG_FILE}: {HASHES_KEY!r} must map file names to hex digests, "
                              f"got {recorded!r}")
    for name, data in contents.items():
        expected = recorded.get(name)
        if expected is not None and _sha256(data) != expected.lower():
            raise CheckpointError(
                f"{folder / name}: its content does not match the SHA-256 hash recorded in {CONFIG_FILE} when the "
                "checkpoint was saved (the file is corrupt or was modified); copy the checkpoint again from its "
                "source, or export it again"
            )


def check_finite(tensors: Mapping[str, torch.Tensor], source: str) -> None:
    """Refuse the first floating tensor of ``tensors`` holding a NaN or an Inf.

    A non-finite weight makes every chunk NaN; caught here it is one clear error at load instead
    of a stalled episode. The hash cannot catch it in a checkpoint saved without one, nor in a
    diverged training run whose save hashed the NaN.

    Raises:
        CheckpointError: naming the tensor (as ``source`` names it) and its count of NaN/Inf values.
    """
    for name, tensor in tensors.items():
        count = _non_finite_count(tensor) if tensor.is_floating_point() else 0
        if count:
            raise CheckpointError(
                f"{source}: tensor {name} holds {count} NaN/Inf values (of {tensor.numel()}); the checkpoint is corrupt "
                "or its training diverged: copy or export it again, or use an earlier checkpoint"
            )


def _non_finite_count(tensor: torch.Tensor) -> int:
    """How many values of the floating ``tensor`` are NaN or Inf.

    A NaN or Inf anywhere makes the sum NaN or Inf, so a finite float32 sum proves them all
    finite: one reduction, several times faster than ``isfinite`` on float16 (the shipped
    12M float16 weights: 10-30 ms against 50-150 ms). Only a non-finite sum (which large finite
    values could also give, by overflow) is counted exactly.
    """
    if bool(torch.isfinite(tensor.sum(dtype=torch.float32))):
        return 0
    return int(tensor.numel() - int(torch.isfinite(tensor).sum()))


def check_policy_finite(policy: ACTPolicy, source: str) -> None:
    """:func:`check_finite` on ``policy``'s weights, named ``model.*`` as in the files (its
    statistics are checked by :class:`ACTPolicy` itself)."""
    check_finite({f"model.{k}": v for k, v in policy.model.state_dict().items()}, source)


def load_checkpoint(folder: str | Path, **config_overrides: Any) -> ACTPolicy:
    """Load one of our checkpoints as an :class:`ACTPolicy` (eval mode).

    ``config_overrides`` replace config fields that do not change the weights' shapes (e.g.
    ``objective``, ``temporal_ensemble_coeff``, ``n_action_steps``).
    The files' structure is checked first (readable, the tensors the config needs), then their
    recorded hashes (:func:`check_hashes`), then that every value is finite (:func:`check_finite`).
    """
    from acorn.policy.lerobot import load_model_weights

    path = Path(folder)
    header = read_header(path)
    try:
        config = ACTConfig.from_dict({**acorn_config_fields(header, path / CONFIG_FILE), **config_overrides})
    except (ConfigError, TypeError, KeyError) as error:
        raise CheckpointError(f"{path / CONFIG_FILE}: invalid config ({error})") from error
    tensors, model_bytes = _load_tensors(path / MODEL_FILE)
    flat, stats_bytes = _load_tensors(path / STATS_FILE)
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
    check_hashes(path, header, {MODEL_FILE: model_bytes, STATS_FILE: stats_bytes})
    check_finite(tensors, str(path / MODEL_FILE))  # the statistics were checked by ACTPolicy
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
        policy = load_lerobot_policy(path, **config_overrides)  # LeRobot records no hashes
        check_policy_finite(policy, str(path / MODEL_FILE))
        policy.eval()
        return policy
    return load_checkpoint(path, **config_overrides)


def load_policy(
    spec: str | Path, *, device: str | torch.device = "cpu", task: str | None = None, **config_overrides: Any
) -> Any:
    """The deployable policy named by ``spec``.

    ``"expert"``: the scripted expert (:class:`acorn.expert.ExpertPolicy`); otherwise a
    checkpoint folder (ours or LeRobot's) wrapped in :class:`acorn.policy.runtime.ACTRuntime`.
    Both offer ``reset()``, ``select_action(observation)`` and ``predict_action_chunk``.
    ``device`` is where an ACT runs: a torch device, or a spec of
    :data:`acorn.policy.device.DEVICE_CHOICES`, resolved first (for the expert too, which runs
    on the CPU whatever it says), so that a GPU asked for on a machine without one is refused
    alike whichever policy is named. ``task`` is the task the expert scripts (default: the
    default task); a checkpoint ignores it (what it learnt is in its weights).

    Raises:
        ConfigError: ``device`` is not a device spec, or names a GPU torch does not see.
    """
    from acorn.policy.device import resolve_device

    resolved = device if isinstance(device, torch.device) else resolve_device(device)
    if str(spec) == "expert":
        try:
            from acorn.expert import ExpertPolicy
        except ImportError as error:
            raise CheckpointError(f"the scripted expert is not available in this build ({error})") from error
        return ExpertPolicy() if task is None else ExpertPolicy(task=task)
    from acorn.policy.runtime import ACTRuntime

    return ACTRuntime(load_act_policy(spec, **config_overrides), device=resolved)
