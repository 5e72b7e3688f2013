"""`acorn train` and `acorn rollout` end to end on a tiny written dataset and checkpoint."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from acorn.cli import main
from acorn.data.writer import DatasetWriter
from acorn.policy.checkpoint import load_checkpoint, load_policy, save_checkpoint
from acorn.policy.modeling_act import ACTPolicy
from acorn.sim.constants import START_ARM_POSE

TINY_SET = ["dim_model=32", "n_heads=2", "dim_feedforward=64", "n_encoder_layers=1", "n_vae_encoder_layers=1",
            "latent_dim=8", "chunk_size=4", "n_action_steps=4", "image_size=[32,32]"]


def _write_dataset(root: Path, episodes: int = 2, steps: int = 10) -> Path:
    rng = np.random.default_rng(0)
    with DatasetWriter(root, fps=50, image_size=(32, 32), command="test") as writer:
        for seed in range(episodes):
            recorder = writer.recorder(seed=seed, object_pose=np.array([0, 0.5, 0.05, 1, 0, 0, 0], float))
            for t in range(steps):
                qpos = rng.normal(size=14) * 0.1
                recorder.add(qpos=qpos, qvel=np.zeros(14), ee_positions=np.zeros(6),
                             image=rng.integers(0, 255, (32, 32, 3), dtype=np.uint8), action=qpos + 0.01,
                             reward=0.0, success=t == steps - 1)
            writer.add(recorder.finish())
    return root


@pytest.mark.slow
def test_train_command_writes_final_checkpoint_log_and_plots(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = _write_dataset(tmp_path / "data")
    out = tmp_path / "run"
    args = ["train", "--objective", "acorn", "--data", str(data), "--out", str(out), "--steps", "2",
            "--batch-size", "2", "--val-fraction", "0.5", "--no-progress", "--final-dtype", "float32"]
    for item in TINY_SET:
        args += ["--set", item]
    assert main(args) == 0
    policy = load_checkpoint(out / "final")
    assert policy.config.objective == "acorn" and policy.config.dim_model == 32
    assert (out / "train_log.csv").is_file() and (out / "lambda_c.png").is_file()
    assert json.loads((out / "run.json").read_text())["val_episodes"] != []


def test_train_command_with_missing_dataset_fails_with_message(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["train", "--data", str(tmp_path / "none"), "--out", str(tmp_path / "run"), "--steps", "1"]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_rollout_command_prints_episodes_and_summary(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                     make_config, stats) -> None:  # type: ignore[no-untyped-def]
    torch.manual_seed(0)
    action = np.concatenate([START_ARM_POSE[:7], START_ARM_POSE[8:15]]).astype(np.float32)
    action[[6, 13]] = 0.5
    stats["action"]["mean"] = action
    stats["action"]["std"][:] = 1e-3
    save_checkpoint(ACTPolicy(make_config(image_size=(96, 128), chunk_size=4, n_action_steps=4), stats),
                    tmp_path / "ckpt")
    assert main(["rollout", "--policy", str(tmp_path / "ckpt"), "--episodes", "2", "--max-steps", "3",
                 "--noise", "normal", "--seed", "5"]) == 0
    out = capsys.readouterr().out
    assert "seed      5" in out and "seed      6" in out and "summary:" in out and "success_rate=" in out


def test_rollout_command_with_unknown_noise_lists_presets(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as refused:  # argparse refuses it before anything loads
        main(["rollout", "--policy", "expert", "--episodes", "1", "--noise", "storm"])
    assert refused.value.code == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'storm'" in err and all(name in err for name in ("none", "light", "normal", "heavy"))


def test_load_policy_expert_gives_the_scripted_expert() -> None:
    from acorn.expert import ExpertPolicy

    assert isinstance(load_policy("expert"), ExpertPolicy)
