"""Training loop on a tiny synthetic in-memory dataset of ChunkSampleDataset's form."""

from __future__ import annotations

import csv
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest
import torch
from torch.utils.data import Dataset

from acorn.errors import ConfigError
from acorn.policy.checkpoint import load_checkpoint, save_checkpoint
from acorn.policy.modeling_act import ACTPolicy
from acorn.policy.training import TrainData, Trainer, TrainOptions, load_training_state, split_episodes

TINY = dict(image_size=(32, 32), chunk_size=8, n_action_steps=8, dim_model=32, n_heads=2, dim_feedforward=64,
            n_encoder_layers=1, n_decoder_layers=1, n_vae_encoder_layers=1, latent_dim=8, batch_size=4,
            optimizer_lr=1e-3, optimizer_lr_backbone=1e-3)


class SyntheticSamples(Dataset):
    """Episodes of smooth state-dependent actions; images carry the episode's brightness."""

    def __init__(self, episodes: Sequence[int], chunk: int, size: tuple[int, int], length: int = 12) -> None:
        self.items = []
        for episode in episodes:
            rng = np.random.default_rng(episode)
            base = rng.normal(size=14).astype(np.float32) * 0.3
            image = np.full((3, *size), (episode % 5) / 5.0, np.float32)
            for t in range(length):
                steps = np.arange(t, t + chunk)
                actions = base + 0.05 * np.minimum(steps, length - 1)[:, None].astype(np.float32)
                self.items.append({
                    "observation.state": torch.from_numpy(base + 0.05 * t),
                    "observation.images.top": torch.from_numpy(image),
                    "action": torch.from_numpy(actions.astype(np.float32)),
                    "action_is_pad": torch.from_numpy(steps >= length),
                })

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        return self.items[i]


def synthetic_data(num_episodes: int = 6) -> TrainData:
    stats = {
        "observation.state": {"mean": np.zeros(14, np.float32), "std": np.full(14, 0.5, np.float32)},
        "action": {"mean": np.zeros(14, np.float32), "std": np.full(14, 0.5, np.float32)},
        "observation.images.top": {"mean": np.full((3, 1, 1), 0.4, np.float32),
                                   "std": np.full((3, 1, 1), 0.3, np.float32)},
    }
    return TrainData(stats=stats, num_episodes=num_episodes, make_samples=SyntheticSamples)


def options(out: Path, objective: str = "act", steps: int = 30, **kw: object) -> TrainOptions:
    values: dict[str, object] = dict(val_every=5, checkpoint_every=5, val_samples=8)
    values.update(kw)
    return TrainOptions(objective=objective, preset="compact", out=out, steps=steps, seed=0, log_every=1,
                        progress=False, final_dtype="float32", config_overrides=dict(TINY), **values)  # type: ignore[arg-type]


def _train_losses(out: Path) -> list[float]:
    return [float(r["loss"]) for r in csv.DictReader((out / "train_log.csv").open()) if r["split"] == "train"]


@pytest.mark.parametrize("objective", ["act", "acorn"])
def test_tiny_training_run_lowers_the_loss(tmp_path: Path, objective: str) -> None:
    Trainer(options(tmp_path / "run", objective, steps=14, checkpoint_every=14, val_every=14), synthetic_data()).run()
    losses = _train_losses(tmp_path / "run")
    assert np.mean(losses[-5:]) < 0.5 * np.mean(losses[:5])


def test_acorn_run_logs_curriculum_weight_and_writes_plots(tmp_path: Path) -> None:
    out = tmp_path / "run"
    Trainer(options(out, "acorn", steps=5), synthetic_data()).run()
    rows = list(csv.DictReader((out / "train_log.csv").open()))
    assert all(0.0 < float(r["lambda_c"]) <= 1.0 for r in rows if r["split"] == "train")
    assert any(r["split"] == "val" for r in rows)
    assert (out / "loss_curves.png").stat().st_size > 0 and (out / "lambda_c.png").stat().st_size > 0
    assert load_checkpoint(out / "final").config.objective == "acorn"


def test_resumed_run_continues_like_uninterrupted_run(tmp_path: Path) -> None:
    data = synthetic_data()
    Trainer(options(tmp_path / "full", steps=8, checkpoint_every=4), data).run()
    Trainer(options(tmp_path / "cut", steps=4, checkpoint_every=4), data).run()
    resumed = Trainer(options(tmp_path / "cut", steps=8, checkpoint_every=4), data)
    assert resumed.start_step == 4
    resumed.run()
    full, cut = _train_losses(tmp_path / "full"), _train_losses(tmp_path / "cut")
    assert len(cut) == len(full) == 8
    np.testing.assert_allclose(cut[4:], full[4:], rtol=1e-4, atol=1e-5)


def test_resume_drops_log_rows_logged_after_the_checkpoint(tmp_path: Path) -> None:
    out = tmp_path / "run"
    Trainer(options(out, steps=2, checkpoint_every=1), synthetic_data()).run()
    (out / "latest.json").write_text(json.dumps({"step": 1, "checkpoint": "checkpoints/step_00000001"}))
    Trainer(options(out, steps=2, checkpoint_every=1), synthetic_data())
    assert [int(r["step"]) for r in csv.DictReader((out / "train_log.csv").open())] == [1]


def test_resume_with_other_objective_is_refused(tmp_path: Path) -> None:
    Trainer(options(tmp_path / "run", "act", steps=1), synthetic_data()).run()
    with pytest.raises(ConfigError, match="objective"):
        Trainer(options(tmp_path / "run", "acorn", steps=2), synthetic_data())


def test_non_empty_out_folder_without_run_is_refused(tmp_path: Path) -> None:
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "notes.txt").write_text("x")
    with pytest.raises(ConfigError, match="not overwriting"):
        Trainer(options(tmp_path / "run"), synthetic_data())


def test_training_state_is_saved_without_pickle(tmp_path: Path) -> None:
    out = tmp_path / "run"
    Trainer(options(out, steps=2), synthetic_data()).run()
    folder = out / json.loads((out / "latest.json").read_text())["checkpoint"]
    assert sorted(p.name for p in folder.iterdir()) == [
        "config.json", "model.safetensors", "stats.safetensors", "training_state.json", "training_state.safetensors"
    ]
    policy = load_checkpoint(folder)
    from acorn.policy.training import build_optimizer

    assert load_training_state(build_optimizer(policy), folder) == 2


def test_init_fine_tunes_from_checkpoint_keeping_its_shape(tmp_path: Path) -> None:
    from acorn.policy.configuration_act import ACTConfig

    torch.manual_seed(0)
    base = ACTPolicy(ACTConfig(**TINY), synthetic_data().stats)
    save_checkpoint(base, tmp_path / "base")
    trainer = Trainer(TrainOptions(objective="acorn", out=tmp_path / "ft", init=str(tmp_path / "base"), steps=2,
                                   progress=False, val_every=1, checkpoint_every=2), synthetic_data())
    assert trainer.policy.config.dim_model == 32 and trainer.policy.config.objective == "acorn"
    torch.testing.assert_close(trainer.policy.model.action_head.weight, base.model.action_head.weight)


def test_split_holds_out_episodes_disjointly() -> None:
    train, val = split_episodes(20, 0.1, seed=0)
    assert len(val) == 2 and not set(train) & set(val) and sorted(train + val) == list(range(20))


def test_float16_export_stays_close_to_float32(tmp_path: Path) -> None:
    from acorn.policy.configuration_act import ACTConfig

    torch.manual_seed(0)
    policy = ACTPolicy(ACTConfig(**TINY), synthetic_data().stats)
    save_checkpoint(policy, tmp_path / "half", weights_dtype="float16")
    batch = {"observation.state": torch.zeros(1, 14), "observation.images.top": torch.full((1, 3, 32, 32), 0.5)}
    torch.testing.assert_close(load_checkpoint(tmp_path / "half").predict_action_chunk(batch),
                               policy.predict_action_chunk(batch), atol=2e-2, rtol=1e-2)


def test_init_from_lerobot_checkpoint_keeps_its_weights_and_statistics(tmp_path: Path) -> None:
    fixture = Path(__file__).resolve().parents[3] / "shared" / "fixtures" / "lerobot" / "legacy" / "dev"
    if not fixture.is_dir():
        pytest.skip("LeRobot fixtures not present")
    trainer = Trainer(TrainOptions(objective="acorn", out=tmp_path / "ft", init=str(fixture), steps=1, batch_size=2,
                                   progress=False), synthetic_data())
    from acorn.policy.checkpoint import load_act_policy

    reference = load_act_policy(fixture)
    assert trainer.policy.config.chunk_size == 20 and trainer.policy.config.objective == "acorn"
    torch.testing.assert_close(trainer.policy.model.action_head.weight, reference.model.action_head.weight)
    torch.testing.assert_close(trainer.policy.stats["action"]["std"], reference.stats["action"]["std"])


def test_a_checkpoint_names_the_task_of_the_data_it_learnt_from(tmp_path: Path) -> None:
    import dataclasses

    from acorn.policy.config_files import checkpoint_task

    data = dataclasses.replace(synthetic_data(), task="insertion")
    Trainer(options(tmp_path / "run", steps=2, checkpoint_every=2, val_every=2), data).run()
    assert checkpoint_task(tmp_path / "run" / "final") == "insertion"
    assert checkpoint_task(tmp_path / "run" / "checkpoints" / "step_00000002") == "insertion"
    Trainer(options(tmp_path / "cube", steps=2, checkpoint_every=2, val_every=2), synthetic_data()).run()
    assert checkpoint_task(tmp_path / "cube" / "final") == "transfer_cube"
