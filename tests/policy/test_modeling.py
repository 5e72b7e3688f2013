"""ACT modules beyond the fixtures: temporal ensembling, queue, image statistics shape."""

from __future__ import annotations

import numpy as np
import torch

from acorn.policy.modeling_act import ACTPolicy, create_sinusoidal_pos_embedding


def test_select_action_with_ensembling_is_the_offline_weighted_average(make_config, stats, make_batch) -> None:  # type: ignore[no-untyped-def]
    torch.manual_seed(0)
    k, m, steps = 5, 0.3, 12
    policy = ACTPolicy(make_config(chunk_size=k, n_action_steps=1, temporal_ensemble_coeff=m), stats)
    batch = make_batch(policy.config)
    observations = [{key: value[t % 2 : t % 2 + 1] for key, value in batch.items() if key.startswith("observation")}
                    for t in range(steps)]
    chunks = [policy.predict_action_chunk(obs)[0] for obs in observations]  # (k, A) each
    policy.reset()
    online = [policy.select_action(obs)[0] for obs in observations]
    for t in range(steps):
        starts = list(range(max(0, t - k + 1), t + 1))  # oldest first
        weights = torch.exp(-m * torch.arange(len(starts), dtype=torch.float64))
        stacked = torch.stack([chunks[s][t - s].double() for s in starts])  # (n, A)
        expected = (weights[:, None] * stacked).sum(0) / weights.sum()
        torch.testing.assert_close(online[t].double(), expected, atol=1e-6, rtol=1e-6)


def test_select_action_replans_every_n_action_steps(make_config, stats, make_batch) -> None:  # type: ignore[no-untyped-def]
    torch.manual_seed(0)
    policy = ACTPolicy(make_config(chunk_size=8, n_action_steps=3), stats)
    obs = {k: v[:1] for k, v in make_batch(policy.config).items() if k.startswith("observation")}
    chunk = policy.predict_action_chunk(obs)[0]
    policy.reset()
    actions = torch.cat([policy.select_action(obs) for _ in range(6)])
    torch.testing.assert_close(actions, torch.cat([chunk[:3], chunk[:3]]), atol=1e-5, rtol=1e-5)


def test_flat_image_statistics_are_broadcast_per_channel(make_config, stats) -> None:  # type: ignore[no-untyped-def]
    stats["observation.images.top"] = {"mean": np.array([0.1, 0.2, 0.3], np.float32),
                                       "std": np.array([0.5, 0.5, 0.5], np.float32)}
    policy = ACTPolicy(make_config(), stats)
    assert policy.stats["observation.images.top"]["mean"].shape == (3, 1, 1)


def test_sinusoidal_table_alternates_sin_and_cos() -> None:
    table = create_sinusoidal_pos_embedding(4, 6)
    assert table[0, 0] == 0.0 and table[0, 1] == 1.0
    assert torch.isclose(table[2, 0], torch.sin(torch.tensor(2.0)))
