"""Shared helpers: a tiny ACT config and synthetic statistics/batches."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from acorn.policy.configuration_act import ACTConfig


def tiny_config(**overrides: object) -> ACTConfig:
    values: dict[str, object] = dict(
        image_size=(64, 64), chunk_size=8, n_action_steps=8, dim_model=32, n_heads=2, dim_feedforward=64,
        n_encoder_layers=1, n_decoder_layers=1, n_vae_encoder_layers=1, latent_dim=8, batch_size=4,
        optimizer_lr=1e-3, optimizer_lr_backbone=1e-3, name="tiny",
    )
    values.update(overrides)
    return ACTConfig(**values)  # type: ignore[arg-type]


def synthetic_stats(seed: int = 0) -> dict[str, dict[str, np.ndarray]]:
    rng = np.random.default_rng(seed)
    return {
        "observation.state": {"mean": rng.normal(size=14).astype(np.float32),
                              "std": rng.uniform(0.1, 1, 14).astype(np.float32)},
        "action": {"mean": rng.normal(size=14).astype(np.float32), "std": rng.uniform(0.1, 1, 14).astype(np.float32)},
        "observation.images.top": {"mean": np.full((3, 1, 1), 0.5, np.float32),
                                   "std": np.full((3, 1, 1), 0.25, np.float32)},
    }


def synthetic_batch(config: ACTConfig, batch: int = 2, seed: int = 0) -> dict[str, torch.Tensor]:
    gen = torch.Generator().manual_seed(seed)
    h, w = config.image_size
    return {
        "observation.state": torch.randn(batch, 14, generator=gen),
        "observation.images.top": torch.rand(batch, 3, h, w, generator=gen),
        "action": torch.randn(batch, config.chunk_size, 14, generator=gen),
        "action_is_pad": torch.zeros(batch, config.chunk_size, dtype=torch.bool),
    }


@pytest.fixture(autouse=True)
def _one_thread() -> None:
    # One thread: the 2-core machine is shared, and OpenMP's spinning threads slow down many-fold
    # when oversubscribed. Results do not depend on it (fixture tolerances hold either way).
    torch.set_num_threads(1)


@pytest.fixture()
def make_config():  # type: ignore[no-untyped-def]
    """Factory of tiny ACT configs (keyword overrides)."""
    return tiny_config


@pytest.fixture()
def stats() -> dict[str, dict[str, np.ndarray]]:
    return synthetic_stats()


@pytest.fixture()
def make_batch():  # type: ignore[no-untyped-def]
    """Factory of synthetic raw-unit batches for a config."""
    return synthetic_batch
