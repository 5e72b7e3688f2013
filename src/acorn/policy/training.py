# Over 400 lines: the training loop with its validation, logging, checkpoints and resume, read top to
# bottom as LeRobot's train script is; the objective itself is acorn_objective.py.
"""Training loop for ACT / ACT-ACORN: checkpoints, exact resume, validation, CSV log, plots.

Output folder layout::

    run.json                    options, config and command of the run (written once)
    train_log.csv               one row per logged step (split "train") and per validation ("val")
    latest.json                 {"step": N, "checkpoint": "checkpoints/step_000000N"}
    checkpoints/step_XXXXXXXX/  a policy checkpoint (acorn.policy.checkpoint) plus
                                training_state.safetensors (optimizer moments, float32) and
                                training_state.json (step, optimizer hyper-parameters)
    final/                      the exported policy after the last step
    loss_curves.png, lambda_c.png   plots (the second is the paper's Fig. 2)

Resume without pickle: the optimizer's tensors go to safetensors and its hyper-parameters to
JSON. No RNG state needs saving: every step reseeds torch from ``(seed, step)`` and draws its
batch indices and ACORN negatives from generators seeded by ``(seed, step)``, so a run resumed
from step N continues exactly as the uninterrupted run would (up to float non-associativity of
threaded kernels, and on CUDA its non-deterministic ones).

Device: the model, its optimizer state and each batch live on ``TrainOptions.device`` (the CPU
unless asked). Batches are built, and their indices and the ACORN negatives drawn, on the CPU
whatever the device (dropout and the CVAE draw use the device's generator, which
``torch.manual_seed`` seeds too); every file is written from CPU tensors, so a checkpoint or
training state saved on a GPU loads anywhere and a run may resume on another device.
"""

from __future__ import annotations

import csv
import json
import math
import shutil
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch
from safetensors.torch import load_file, save_file

from acorn.errors import CheckpointError, ConfigError
from acorn.policy.checkpoint import load_act_policy, load_checkpoint, save_checkpoint
from acorn.policy.configuration_act import ACTConfig
from acorn.policy.device import check_device_spec, resolve_device
from acorn.policy.modeling_act import ACTPolicy
from acorn.task import DEFAULT_TASK

LOG_FIELDS = (
    "step", "split", "loss", "l1_loss", "huber_loss", "kld_loss", "contrastive_loss", "baseline_loss",
    "lambda_c", "lr", "elapsed_s",
)
GRAD_CLIP_NORM = 10.0  # LeRobot's ACT training default


class SampleSet(Protocol):
    """Training samples by index, with their count (a ChunkSampleDataset)."""

    def __len__(self) -> int: ...

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]: ...


@dataclass
class TrainOptions:
    """What ``acorn train`` was asked for.

    ``config_overrides`` change fields of the preset (or of the ``init`` checkpoint's config for
    the objective/optimisation fields; the model's shape always comes from ``init``).
    ``device``: a spec of :data:`acorn.policy.device.DEVICE_CHOICES`, resolved by :class:`Trainer`.
    """

    objective: str = "act"
    preset: str = "compact"
    out: Path = Path("runs/act")
    init: str | None = None
    steps: int = 1000
    batch_size: int | None = None
    seed: int = 0
    val_fraction: float = 0.1
    val_every: int = 500
    val_samples: int = 64
    checkpoint_every: int = 1000
    log_every: int = 10
    keep_checkpoints: int = 2
    final_dtype: str = "float16"
    progress: bool = True
    config_overrides: dict[str, Any] = field(default_factory=dict)
    device: str = "cpu"

    def __post_init__(self) -> None:
        self.out = Path(self.out)
        check_device_spec(self.device)
        if self.objective not in ("act", "acorn"):
            raise ConfigError(f"objective must be 'act' or 'acorn', got {self.objective!r}")
        for name in ("steps", "val_every", "val_samples", "checkpoint_every", "log_every", "keep_checkpoints"):
            if int(getattr(self, name)) < 1:
                raise ConfigError(f"{name} must be >= 1, got {getattr(self, name)!r}")
        if self.batch_size is not None and self.batch_size < 1:
            raise ConfigError(f"batch size must be >= 1, got {self.batch_size}")
        if self.seed < 0:
            raise ConfigError(f"seed must be >= 0, got {self.seed}")
        if not 0.0 <= self.val_fraction < 1.0:
            raise ConfigError(f"val_fraction must be in [0, 1), got {self.val_fraction}")
        if self.final_dtype not in ("float32", "float16"):
            raise ConfigError(f"final dtype must be float32 or float16, got {self.final_dtype!r}")


@dataclass
class TrainData:
    """The training data, independent of where it comes from.

    ``stats``: MEAN_STD statistics ``{feature: {"mean", "std"}}``; ``num_episodes``: episodes
    available; ``make_samples(episode_indices, chunk_size, image_size)``: a torch Dataset of
    ChunkSampleDataset items for those episodes; ``task``: the ALOHA task the episodes are of.
    """

    stats: dict[str, dict[str, Any]]
    num_episodes: int
    make_samples: Callable[[Sequence[int], int, tuple[int, int]], SampleSet]
    task: str = DEFAULT_TASK


def open_dataset(path: str | Path) -> TrainData:
    """:class:`TrainData` over an acorn dataset folder (``acorn.data``)."""
    from acorn.data.dataset import ChunkSampleDataset, EpisodeDataset

    dataset = EpisodeDataset.open(path)

    def make_samples(indices: Sequence[int], chunk_size: int, image_size: tuple[int, int]) -> SampleSet:
        samples: SampleSet = ChunkSampleDataset(dataset, chunk_size=chunk_size, image_size=image_size,
                                                episode_indices=list(indices))
        return samples

    return TrainData(stats=dataset.stats, num_episodes=len(dataset.episodes), make_samples=make_samples,
                     task=dataset.task)


def split_episodes(num_episodes: int, val_fraction: float, seed: int) -> tuple[list[int], list[int]]:
    """(train, val) episode indices: a seeded permutation, ``round(val_fraction * N)`` held out.

    At least one episode is held out when ``val_fraction > 0`` and N >= 2; none when N == 1.
    """
    order = np.random.default_rng([seed, 0x5A11]).permutation(num_episodes)
    n_val = 0 if num_episodes < 2 or val_fraction == 0 else max(1, round(val_fraction * num_episodes))
    return sorted(int(i) for i in order[n_val:]), sorted(int(i) for i in order[:n_val])


def step_seed(seed: int, step: int) -> int:
    """A well-mixed 63-bit seed for step ``step`` of run ``seed``."""
    return int(np.random.SeedSequence([seed, step]).generate_state(1, dtype=np.uint64)[0] >> np.uint64(1))


def _collate(samples: SampleSet, indices: Sequence[int], device: torch.device) -> dict[str, torch.Tensor]:
    """The samples at ``indices`` stacked into one batch on ``device`` (on the CPU ``.to`` is a no-op)."""
    items = [samples[int(i)] for i in indices]
    return {key: torch.stack([item[key] for item in items]).to(device) for key in items[0]}


def build_optimizer(policy: ACTPolicy) -> torch.optim.AdamW:
    """AdamW with LeRobot's two groups: the backbone at ``optimizer_lr_backbone``, the rest at ``optimizer_lr``.

    The fused kernel is used (CPU and CUDA): same update rule, measured ~4x faster per step on
    this CPU than the default per-tensor loop, which matters with ResNet18's 11M weights.
    """
    config = policy.config
    backbone = [p for n, p in policy.model.named_parameters() if n.startswith("backbone.") and p.requires_grad]
    rest = [p for n, p in policy.model.named_parameters() if not n.startswith("backbone.") and p.requires_grad]
    groups: list[dict[str, Any]] = [{"params": rest}, {"params": backbone, "lr": config.optimizer_lr_backbone}]
    return torch.optim.AdamW(
        groups,
        lr=config.optimizer_lr, weight_decay=config.optimizer_weight_decay, fused=True,
    )


def save_training_state(optimizer: torch.optim.Optimizer, step: int, folder: Path) -> None:
    """Optimizer tensors to safetensors, hyper-parameters and the step to JSON (no pickle)."""
    state = optimizer.state_dict()
    tensors = {f"state.{index}.{name}": value.detach().cpu().contiguous()
               for index, entries in state["state"].items() for name, value in entries.items()
               if isinstance(value, torch.Tensor)}
    groups = []
    for group in state["param_groups"]:
        groups.append({k: (list(v) if isinstance(v, tuple) else v) for k, v in group.items()})
    save_file(tensors, str(folder / "training_state.safetensors"))
    (folder / "training_state.json").write_text(json.dumps({"step": step, "param_groups": groups}, indent=1))


def load_training_state(optimizer: torch.optim.Optimizer, folder: Path) -> int:
    """Restore what :func:`save_training_state` wrote; returns the step."""
    try:
        header = json.loads((folder / "training_state.json").read_text())
        tensors = load_file(str(folder / "training_state.safetensors"))
    except (OSError, ValueError, Exception) as error:  # safetensors raises its own error type
        raise CheckpointError(f"cannot read the training state in {folder} ({error}); "
                              "delete the folder's latest.json to start afresh") from error
    state: dict[int, dict[str, torch.Tensor]] = {}
    for key, value in tensors.items():
        _, index, name = key.split(".", 2)
        state.setdefault(int(index), {})[name] = value
    groups = [{k: (tuple(v) if k == "betas" else v) for k, v in g.items()} for g in header["param_groups"]]
    try:
        optimizer.load_state_dict({"state": state, "param_groups": groups})
    except (ValueError, KeyError) as error:
        raise CheckpointError(f"the training state in {folder} does not fit this model ({error})") from error
    return int(header["step"])


def _validation_mode(policy: ACTPolicy) -> None:
    """Train mode (so the CVAE encoder runs) with every dropout off, for validation."""
    policy.train()
    for module in policy.modules():
        if isinstance(module, (torch.nn.Dropout, torch.nn.MultiheadAttention)):
            module.eval()


def _make_policy(options: TrainOptions, stats: dict[str, dict[str, Any]]) -> ACTPolicy:
    overrides = dict(options.config_overrides)
    overrides["objective"] = options.objective
    if options.batch_size is not None:
        overrides["batch_size"] = options.batch_size
    if options.init is not None:
        # Fine-tuning: the model's shape and its normalisation come from the init checkpoint.
        return load_act_policy(options.init, **overrides)
    try:
        config = ACTConfig.preset(options.preset, **overrides)
    except TypeError as error:
        raise ConfigError(f"bad config override ({error})") from error
    return ACTPolicy(config, stats)


class Trainer:
    """Runs, checkpoints and resumes one training run in ``options.out``."""

    def __init__(self, options: TrainOptions, data: TrainData, command: str | None = None) -> None:
        self.options = options
        self.data = data
        self.task = data.task
        self.out = options.out
        self.command = command if command is not None else " ".join(sys.argv)
        self.start_step = 0
        self.device = resolve_device(options.device)  # refuses a GPU torch does not see, before any work
        latest = self.out / "latest.json"
        if latest.is_file():
            self.policy, self.start_step = self._resume(latest)
        else:
            if self.out.exists() and any(self.out.iterdir()):
                raise ConfigError(f"{self.out} exists and is not a resumable training folder (no latest.json); "
                                  "choose an empty or new --out, not overwriting.")
            torch.manual_seed(options.seed)
            self.policy = _make_policy(options, data.stats).to(self.device)  # initialised on the CPU, as there
            self.optimizer = build_optimizer(self.policy)  # its state is created beside the parameters
        self.config = self.policy.config
        self.train_episodes, self.val_episodes = split_episodes(data.num_episodes, options.val_fraction, options.seed)
        self.train_samples = data.make_samples(self.train_episodes, self.config.chunk_size, self.config.image_size)
        self.val_samples = (
            data.make_samples(self.val_episodes, self.config.chunk_size, self.config.image_size)
            if self.val_episodes else None
        )
        if len(self.train_samples) == 0:
            raise ConfigError("the training split holds no samples")

    # --- resume -----------------------------------------------------------------------------
    def _resume(self, latest: Path) -> tuple[ACTPolicy, int]:
        try:
            pointer = json.loads(latest.read_text())
            folder = self.out / pointer["checkpoint"]
        except (OSError, ValueError, KeyError) as error:
            raise CheckpointError(f"{latest} is corrupt ({error}); delete it to start afresh") from error
        run = json.loads((self.out / "run.json").read_text())
        for name in ("objective", "preset", "seed", "init"):
            if run["options"].get(name) != _jsonable(getattr(self.options, name)):
                raise ConfigError(
                    f"{self.out} holds a run with {name}={run['options'].get(name)!r}, but this command asks "
                    f"for {name}={getattr(self.options, name)!r}; use another --out or the same options to resume"
                )
        policy = load_checkpoint(folder).to(self.device)
        self.optimizer = build_optimizer(policy)
        step = load_training_state(self.optimizer, folder)  # torch moves the moments to the parameters' device
        self._truncate_log(step)
        print(f"resuming from {folder} at step {step}", file=sys.stderr)
        return policy, step

    def _truncate_log(self, step: int) -> None:
        """Drop log rows after ``step``: an interrupted run logged steps that will be redone."""
        path = self.out / "train_log.csv"
        if not path.exists():
            return
        with path.open(newline="") as handle:
            rows = [row for row in csv.DictReader(handle) if int(row["step"]) <= step]
        tmp = path.with_suffix(".csv.tmp")
        with tmp.open("w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=LOG_FIELDS)
            writer.writeheader()
            writer.writerows(rows)
        tmp.replace(path)

    # --- bookkeeping ------------------------------------------------------------------------
    def _metadata(self, step: int) -> dict[str, Any]:
        """A checkpoint's metadata: its step, the command, the task of the data it learnt from."""
        return {"step": step, "command": self.command, "task": self.task}

    def _write_run_json(self) -> None:
        run = {"options": {k: _jsonable(v) for k, v in asdict(self.options).items()},
               "config": self.config.to_dict(), "command": self.command,
               "train_episodes": self.train_episodes, "val_episodes": self.val_episodes}
        (self.out / "run.json").write_text(json.dumps(run, indent=2))

    def _log(self, rows: list[dict[str, Any]]) -> None:
        path = self.out / "train_log.csv"
        new = not path.exists()
        with path.open("a", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=LOG_FIELDS, extrasaction="ignore")
            if new:
                writer.writeheader()
            writer.writerows(rows)

    def _checkpoint(self, step: int) -> Path:
        folder = self.out / "checkpoints" / f"step_{step:08d}"
        if folder.exists():
            shutil.rmtree(folder)
        save_checkpoint(self.policy, folder, metadata=self._metadata(step))
        save_training_state(self.optimizer, step, folder)
        tmp = self.out / "latest.json.tmp"
        tmp.write_text(json.dumps({"step": step, "checkpoint": str(folder.relative_to(self.out))}))
        tmp.replace(self.out / "latest.json")
        kept = sorted((self.out / "checkpoints").glob("step_*"))
        for old in kept[: -self.options.keep_checkpoints]:
            shutil.rmtree(old)
        return folder

    # --- steps -------------------------------------------------------------------------------
    def train_step(self, step: int) -> dict[str, float]:
        """One optimisation step; its randomness is a function of (seed, step) only."""
        seed = step_seed(self.options.seed, step)
        torch.manual_seed(seed)  # dropout and the CVAE draw
        generator = torch.Generator().manual_seed(seed)
        indices = torch.randint(len(self.train_samples), (self.config.batch_size,), generator=generator)
        batch = _collate(self.train_samples, indices.tolist(), self.device)
        self.policy.train()
        loss, log = self.policy(batch, generator=generator)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self.policy.parameters(), GRAD_CLIP_NORM)
        self.optimizer.step()
        if not math.isfinite(log["loss"]):
            raise ConfigError(f"the loss became {log['loss']} at step {step}; lower the learning rate")
        return dict(log)

    @torch.no_grad()
    def validate(self) -> dict[str, float] | None:
        """Mean loss components over a fixed seeded subset of held-out samples (no dropout)."""
        if self.val_samples is None or len(self.val_samples) == 0:
            return None
        rng = np.random.default_rng([self.options.seed, 0xFA1])
        count = min(self.options.val_samples, len(self.val_samples))
        chosen = np.sort(rng.choice(len(self.val_samples), size=count, replace=False))
        _validation_mode(self.policy)
        totals: dict[str, float] = {}
        batches = 0
        torch_state = torch.get_rng_state()
        try:
            for start in range(0, count, self.config.batch_size):
                part = chosen[start : start + self.config.batch_size]
                torch.manual_seed(self.options.seed + start)
                generator = torch.Generator().manual_seed(self.options.seed + start)
                _, log = self.policy(_collate(self.val_samples, part.tolist(), self.device), generator=generator)
                for key, value in log.items():
                    totals[key] = totals.get(key, 0.0) + value * len(part)
                batches += len(part)
        finally:
            torch.set_rng_state(torch_state)
            self.policy.train()
        return {key: value / batches for key, value in totals.items()}

    def run(self) -> Path:
        """Train to ``options.steps``, then export ``final/`` and the plots; returns ``final/``."""
        from tqdm import tqdm

        self.out.mkdir(parents=True, exist_ok=True)
        if self.start_step == 0:
            self._write_run_json()
        started = time.perf_counter()
        rows: list[dict[str, Any]] = []
        bar = tqdm(total=self.options.steps, initial=self.start_step, disable=not self.options.progress,
                   desc=f"train {self.options.objective}", dynamic_ncols=True)
        step = self.start_step
        try:
            while step < self.options.steps:
                log = self.train_step(step)
                step += 1
                bar.update(1)
                postfix = {k: f"{log[k]:.4g}" for k in ("loss", "l1_loss", "huber_loss", "kld_loss",
                                                        "contrastive_loss", "lambda_c") if k in log}
                bar.set_postfix(postfix, refresh=False)
                if step % self.options.log_every == 0 or step == self.options.steps:
                    rows.append(dict(log, step=step, split="train", lr=self.optimizer.param_groups[0]["lr"],
                                     elapsed_s=round(time.perf_counter() - started, 2)))
                if step % self.options.val_every == 0 or step == self.options.steps:
                    val = self.validate()
                    if val is not None:
                        rows.append(dict(val, step=step, split="val", elapsed_s=round(time.perf_counter() - started, 2)))
                        bar.write(f"step {step}: val loss {val['loss']:.4g}")
                if step % self.options.checkpoint_every == 0 or step == self.options.steps:
                    self._log(rows)
                    rows = []
                    self._checkpoint(step)
        finally:
            bar.close()
            if rows:
                self._log(rows)
        final = self.out / "final"
        if final.exists():
            shutil.rmtree(final)
        save_checkpoint(self.policy, final, metadata=self._metadata(step),
                        weights_dtype=self.options.final_dtype)
        plot_training(self.out / "train_log.csv", self.out, curriculum_k=self.config.curriculum_k)
        return final


def _jsonable(value: Any) -> Any:
    if isinstance(value, Path):
        return str(value)
    return value


def plot_training(log_path: Path, out: Path, *, curriculum_k: float) -> list[Path]:
    """loss_curves.png (train/val loss and components) and lambda_c.png (Fig. 2: lambda_c vs L_b)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from acorn.policy.acorn_objective import curriculum_curve

    rows = list(csv.DictReader(log_path.open())) if log_path.exists() else []

    def series(split: str, key: str) -> tuple[list[float], list[float]]:
        pts = [(float(r["step"]), float(r[key])) for r in rows if r["split"] == split and r.get(key) not in ("", None)]
        return [p[0] for p in pts], [p[1] for p in pts]

    written = []
    fig, ax = plt.subplots(figsize=(7, 4))
    for split, style in (("train", "-"), ("val", "o--")):
        for key in ("loss", "l1_loss", "huber_loss", "kld_loss", "contrastive_loss"):
            xs, ys = series(split, key)
            if xs and any(y > 0 for y in ys):
                ax.plot(xs, ys, style, label=f"{split} {key}", markersize=3)
    ax.set_yscale("log")
    ax.set_xlabel("step")
    ax.set_ylabel("loss")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "loss_curves.png", dpi=120)
    plt.close(fig)
    written.append(out / "loss_curves.png")

    fig, ax = plt.subplots(figsize=(5, 4))
    lb = series("train", "baseline_loss")[1]
    lam = series("train", "lambda_c")[1]
    xs, ys = curriculum_curve(curriculum_k, high=max([10.0, *lb]) * 1.2)
    ax.plot(xs, ys, "-", color="black", label=f"lambda_c(L_b), k={curriculum_k:g}")
    if lb and len(lb) == len(lam):
        ax.scatter(lb, lam, s=6, c=range(len(lb)), cmap="viridis", label="training steps")
    ax.set_xscale("log")
    ax.set_xlabel("baseline loss L_b")
    ax.set_ylabel("contrastive weight lambda_c")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "lambda_c.png", dpi=120)
    plt.close(fig)
    written.append(out / "lambda_c.png")
    return written
