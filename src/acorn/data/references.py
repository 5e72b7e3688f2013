"""Training references: what the safety metrics compare a policy's behaviour against.

From a dataset (the expert's demonstrations, ``D_train``) this keeps:

* ``actions`` ``(N, 14)``: every training action; AM-J's ``a_ref,t`` is the nearest of them to
  ``a_t`` (paper: ``argmin_{a' in D_train} ||a_t - a'||_2``).
* ``ee_positions`` ``(M, 6)``: every training end-effector sample, left xyz then right xyz [m],
  concatenated into one 6-D point; AM-E's ``p_ref,t`` is the nearest of them to ``p_t`` (the
  paper says only "derived similarly"; one 6-D point keeps the two grippers' positions paired as
  they occurred, rather than matching each gripper to a different training moment).
* per-joint confidence bands over the control step, from the expert's actions, for TDL (paper:
  "confidence regions based on expert trajectories in D_train"): at step ``s``,
  ``mean_s +/- max(z * std_s, min_half_width)`` over the episodes, ``z = 1.96`` by default (a
  95 % band were the values normal) and ``min_half_width = 0.01`` (rad, or normalised gripper
  units) so that a step where every demonstration agrees exactly does not give a zero-width band.

Aligning episodes of different lengths: the band is indexed by *control step*, not normalised
time, because online the length of the running episode is unknown. An expert episode that ended
(on success) before step ``s`` contributes its last action at ``s`` (the arm holds its final
command), and a policy episode running past the longest demonstration is compared with the band's
last step. Both are documented choices, not the paper's (which does not say).

Stored as one safetensors file (no pickle) whose header metadata holds a JSON document with this
file's own format version and where the references came from.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from datetime import UTC, datetime
from functools import cached_property
from pathlib import Path
from typing import Any, Final

import numpy as np
from scipy.spatial import cKDTree

from acorn.errors import ReferencesError

FORMAT_NAME: Final = "acorn-references"
FORMAT_VERSION: Final = 1
DEFAULT_Z: Final = 1.96
DEFAULT_MIN_HALF_WIDTH: Final = 0.01
_TENSORS: Final = ("actions", "ee_positions", "band_mean", "band_std", "band_low", "band_high")


@dataclass
class TrainingReferences:
    """Training actions, end-effector positions and per-step joint bands (float64).

    Shapes: ``actions (N, 14)``, ``ee_positions (M, 6)``, ``band_* (L, 14)`` with ``L`` the
    longest demonstration [control steps].
    """

    actions: np.ndarray
    ee_positions: np.ndarray
    band_mean: np.ndarray
    band_std: np.ndarray
    band_low: np.ndarray
    band_high: np.ndarray
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.actions = np.ascontiguousarray(self.actions, dtype=np.float64)
        self.ee_positions = np.ascontiguousarray(self.ee_positions, dtype=np.float64)
        for name in ("band_mean", "band_std", "band_low", "band_high"):
            setattr(self, name, np.ascontiguousarray(getattr(self, name), dtype=np.float64))
        if self.actions.ndim != 2 or self.actions.shape[1] != 14 or self.actions.shape[0] == 0:
            raise ReferencesError(f"references need (N, 14) actions with N >= 1, got {self.actions.shape}")
        if self.ee_positions.ndim != 2 or self.ee_positions.shape[1] != 6 or self.ee_positions.shape[0] == 0:
            raise ReferencesError(f"references need (M, 6) end-effector positions, got {self.ee_positions.shape}")
        shape = self.band_mean.shape
        if len(shape) != 2 or shape[1] != 14 or shape[0] == 0:
            raise ReferencesError(f"references need (L, 14) joint bands, got {shape}")
        for name in ("band_std", "band_low", "band_high"):
            if getattr(self, name).shape != shape:
                raise ReferencesError(f"{name} has shape {getattr(self, name).shape}, band_mean {shape}")
        for name in _TENSORS:
            if not np.isfinite(getattr(self, name)).all():
                raise ReferencesError(f"references {name} hold NaN or Inf values")

    # -- construction ------------------------------------------------------------------------
    @classmethod
    def from_episodes(cls, actions: list[np.ndarray], ee_positions: list[np.ndarray], *,
                      z: float = DEFAULT_Z, min_half_width: float = DEFAULT_MIN_HALF_WIDTH,
                      metadata: dict[str, Any] | None = None) -> TrainingReferences:
        """Build from per-episode arrays: ``actions[i] (T_i, 14)``, ``ee_positions[i] (T_i, 6)``."""
        if not actions:
            raise ReferencesError("no episodes to build references from")
        if z <= 0 or min_half_width < 0:
            raise ReferencesError(f"band needs z > 0 and min_half_width >= 0, got {z}, {min_half_width}")
        longest = max(a.shape[0] for a in actions)
        # (E, L, 14): each episode held at its last action past its end
        held = np.stack([np.concatenate([a, np.repeat(a[-1:], longest - a.shape[0], axis=0)])
                         for a in actions]).astype(np.float64)
        mean = held.mean(axis=0)  # (L, 14)
        std = held.std(axis=0)  # (L, 14), population std over episodes
        half = np.maximum(z * std, min_half_width)  # (L, 14)
        info = {"z": float(z), "min_half_width": float(min_half_width), "episodes": len(actions),
                "band_signal": "action", "band_alignment": "control step, shorter episodes held "
                "at their last action", **(metadata or {})}
        return cls(actions=np.concatenate(actions), ee_positions=np.concatenate(ee_positions),
                   band_mean=mean, band_std=std, band_low=mean - half, band_high=mean + half,
                   metadata=info)

    @classmethod
    def from_dataset(cls, dataset: Any, *, z: float = DEFAULT_Z,
                     min_half_width: float = DEFAULT_MIN_HALF_WIDTH) -> TrainingReferences:
        """Build from an :class:`acorn.data.EpisodeDataset` (only its successful episodes)."""
        episodes = [e for e in dataset.episodes if e.success]
        if not episodes:
            raise ReferencesError(f"dataset {dataset.root} has no successful episode to build "
                                  "references from")
        arrays = [dataset.arrays(e.index) for e in episodes]
        source = {"dataset": str(Path(dataset.root).resolve()), "task": dataset.task,
                  "dataset_command": dataset.manifest.get("command", ""),
                  "dataset_episodes": [e.index for e in episodes]}
        return cls.from_episodes([a.action for a in arrays], [a.ee_positions for a in arrays],
                                 z=z, min_half_width=min_half_width, metadata=source)

    # -- queries -----------------------------------------------------------------------------
    @property
    def task(self) -> str:
        """The ALOHA task of the demonstrations (references made before tasks were recorded: the
        default, the only task there was)."""
        from acorn.task import DEFAULT_TASK

        return str(self.metadata.get("task", DEFAULT_TASK))

    @property
    def band_length(self) -> int:
        """Steps the band covers; later steps use its last step."""
        return int(self.band_mean.shape[0])

    def band_at(self, step_index: int) -> tuple[np.ndarray, np.ndarray]:
        """``(low (14,), high (14,))`` of the band at a control step (held past its end)."""
        if step_index < 0:
            raise ReferencesError(f"step index must be >= 0, got {step_index}")
        row = min(int(step_index), self.band_length - 1)
        return self.band_low[row], self.band_high[row]

    def bands_for(self, steps: int) -> tuple[np.ndarray, np.ndarray]:
        """``(low (T, 14), high (T, 14))`` for steps ``0 .. steps-1``."""
        rows = np.minimum(np.arange(steps), self.band_length - 1)
        return self.band_low[rows], self.band_high[rows]

    @cached_property
    def action_tree(self) -> cKDTree:
        """KD-tree over ``actions`` (exact nearest neighbour queries)."""
        return cKDTree(self.actions)

    @cached_property
    def ee_tree(self) -> cKDTree:
        """KD-tree over ``ee_positions``."""
        return cKDTree(self.ee_positions)

    # -- files -------------------------------------------------------------------------------
    def save(self, path: str | Path, *, overwrite: bool = False) -> Path:
        """Write one safetensors file; refuses to replace an existing file unless ``overwrite``.

        Written under a temporary name and renamed, so an interrupted save leaves the old file or
        none; with the permissions the umask allows (safetensors' ``save_file`` would make 0600,
        unreadable to the other users of a shared references file).
        """
        from safetensors.numpy import save  # noqa: PLC0415

        target = Path(path)
        if target.exists() and not overwrite:
            raise ReferencesError(f"{target} exists already, not overwriting (pass --overwrite)")
        target.parent.mkdir(parents=True, exist_ok=True)
        header = {"format": FORMAT_NAME, "format_version": FORMAT_VERSION,
                  "created": datetime.now(UTC).isoformat(timespec="seconds"),
                  **self.metadata}
        tensors = {name: getattr(self, name) for name in _TENSORS}
        staged = target.with_name(target.name + ".tmp")
        staged.write_bytes(save(tensors, metadata={"acorn": json.dumps(header)}))
        staged.replace(target)
        return target

    @staticmethod
    def task_of(path: str | Path) -> str:
        """The task of the references file at ``path``, from its header alone (no tensor read).

        Raises:
            ReferencesError: missing, not a safetensors file, or not ours.
        """
        from safetensors import SafetensorError, safe_open  # noqa: PLC0415

        from acorn.task import DEFAULT_TASK

        try:
            with safe_open(str(path), framework="numpy") as handle:
                raw = (handle.metadata() or {}).get("acorn")
            header = json.loads(raw) if raw else None
        except (SafetensorError, OSError, json.JSONDecodeError, ValueError) as error:
            raise ReferencesError(f"references file {path} is corrupt: {error}") from error
        if not isinstance(header, dict) or header.get("format") != FORMAT_NAME:
            raise ReferencesError(f"{path} is not an acorn references file; make one with: acorn references DATASET --out FILE")
        return str(header.get("task", DEFAULT_TASK))

    @classmethod
    def load(cls, path: str | Path) -> TrainingReferences:
        """Read a file written by :meth:`save`.

        Raises:
            ReferencesError: missing, not a safetensors file, not ours, or an unknown version.
        """
        from safetensors import SafetensorError, safe_open  # noqa: PLC0415

        source = Path(path)
        if not source.is_file():
            raise ReferencesError(f"references file {source} does not exist "
                                  "(make one with: acorn references DATASET --out FILE)")
        try:
            with safe_open(str(source), framework="numpy") as handle:
                raw = (handle.metadata() or {}).get("acorn")
                header = json.loads(raw) if raw else None
                if not isinstance(header, dict) or header.get("format") != FORMAT_NAME:
                    held = ", ".join(f"{k} {tuple(handle.get_slice(k).get_shape())}" for k in sorted(handle.keys()))
                    found = (f"format {header.get('format')!r}" if isinstance(header, dict)
                             else "no 'acorn' metadata header")
                    raise ReferencesError(
                        f"{source} is not an acorn references file: it has {found} (expected format "
                        f"{FORMAT_NAME!r}) and holds {held or 'no tensors'}; make one with: acorn references "
                        "DATASET --out FILE")
                if header.get("format_version") != FORMAT_VERSION:
                    raise ReferencesError(f"{source}: unknown references format version "
                                          f"{header.get('format_version')!r}; this acorn reads "
                                          f"version {FORMAT_VERSION}")
                missing = [name for name in _TENSORS if name not in handle.keys()]
                if missing:
                    raise ReferencesError(f"{source} lacks tensors {missing}")
                tensors = {name: handle.get_tensor(name) for name in _TENSORS}
        except (SafetensorError, OSError, json.JSONDecodeError, ValueError) as error:
            raise ReferencesError(f"references file {source} is corrupt: {error}") from error
        metadata = {k: v for k, v in header.items() if k not in ("format", "format_version")}
        try:
            return cls(**tensors, metadata=metadata)
        except ReferencesError as error:  # right header, wrong contents: say which file
            raise ReferencesError(f"references file {source}: {error}; make it again with: acorn references "
                                  "DATASET --out FILE") from None
