import numpy as np
import pytest

from acorn.deploy.chunking import ChunkingConfig, ChunkPlan
from acorn.errors import ConfigError


def _chunks(n_chunks: int, k: int, d: int = 14, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=(n_chunks, k, d))  # (T, k, D)


def _offline_ensemble(chunks: np.ndarray, m: float) -> np.ndarray:
    """Reference: chunk t predicted at step t; action t = sum_i w_i a_i / sum_i w_i over every
    chunk covering t, i = 0 the oldest, w_i = exp(-m i)."""
    steps, k, _ = chunks.shape
    actions = []
    for t in range(steps):
        predictions = [chunks[s, t - s] for s in range(max(0, t - k + 1), t + 1)]  # oldest first
        weights = np.exp(-m * np.arange(len(predictions)))
        actions.append(np.tensordot(weights, np.stack(predictions), axes=1) / weights.sum())
    return np.stack(actions)


def _lerobot_online_ensemble(chunks: np.ndarray, m: float) -> np.ndarray:
    """numpy port of LeRobot's ACTTemporalEnsembler.update (running weighted mean)."""
    steps, k, _ = chunks.shape
    weights = np.exp(-m * np.arange(k))
    cumsum = np.cumsum(weights)
    ensembled, counts, out = None, None, []
    for t in range(steps):
        actions = chunks[t].copy()
        if ensembled is None:
            ensembled, counts = actions, np.ones(k, dtype=int)
        else:
            ensembled = ensembled * cumsum[counts - 1][:, None]
            ensembled += actions[:-1] * weights[counts][:, None]  # (k-1, D)
            ensembled /= cumsum[counts][:, None]
            counts = np.minimum(counts + 1, k)
            ensembled = np.concatenate([ensembled, actions[-1:]])
            counts = np.concatenate([counts, [1]])
        out.append(ensembled[0])
        ensembled, counts = ensembled[1:], counts[1:]
    return np.stack(out)


@pytest.mark.parametrize("m", [0.0, 0.01, 0.5])
def test_online_ensemble_equals_offline_computation(m):
    chunks = _chunks(30, 8)
    plan = ChunkPlan(ChunkingConfig(n_action_steps=1, temporal_ensemble_coeff=m))
    online = []
    for t in range(len(chunks)):
        assert plan.needs_chunk(t)
        plan.add_chunk(t, chunks[t])
        online.append(plan.action_for(t))
    np.testing.assert_allclose(np.stack(online), _offline_ensemble(chunks, m), rtol=0, atol=1e-12)


def test_online_ensemble_equals_lerobot_update_rule():
    chunks = _chunks(25, 6, seed=3)
    plan = ChunkPlan(ChunkingConfig(n_action_steps=1, temporal_ensemble_coeff=0.1))
    online = []
    for t in range(len(chunks)):
        plan.add_chunk(t, chunks[t])
        online.append(plan.action_for(t))
    np.testing.assert_allclose(np.stack(online), _lerobot_online_ensemble(chunks, 0.1), atol=1e-12)


def test_queue_mode_replans_every_n_action_steps_and_plays_rows_in_order():
    k, n = 10, 4
    chunks = _chunks(5, k)
    plan = ChunkPlan(ChunkingConfig(n_action_steps=n))
    actions, anchors = [], []
    for t in range(12):
        if plan.needs_chunk(t):
            plan.add_chunk(t, chunks[len(anchors)])
            anchors.append(t)
        actions.append(plan.action_for(t))
    assert anchors == [0, 4, 8]
    expected = [chunks[t // n][t % n] for t in range(12)]  # LeRobot's queue: rows 0..n-1
    np.testing.assert_array_equal(np.stack(actions), np.stack(expected))


def test_queue_depth_counts_the_actions_left_after_the_step():
    plan = ChunkPlan(ChunkingConfig(n_action_steps=4))
    plan.add_chunk(0, np.zeros((10, 14)))
    assert [plan.remaining(t) for t in range(5)] == [3, 2, 1, 0, 0]


def test_late_chunk_skips_rows_already_in_the_past():
    plan = ChunkPlan(ChunkingConfig(n_action_steps=5))
    chunk = np.arange(10 * 14, dtype=float).reshape(10, 14)
    plan.add_chunk(3, chunk)  # predicted from step 3, landed at step 6
    np.testing.assert_array_equal(plan.action_for(6), chunk[3])


def test_old_chunk_keeps_playing_past_n_action_steps_until_the_next_lands():
    plan = ChunkPlan(ChunkingConfig(n_action_steps=2))
    chunk = np.arange(6 * 14, dtype=float).reshape(6, 14)
    plan.add_chunk(0, chunk)
    np.testing.assert_array_equal(plan.action_for(4), chunk[4])
    assert plan.action_for(6) is None  # the chunk is used up


def test_chunk_with_nan_is_refused():
    plan = ChunkPlan(ChunkingConfig(n_action_steps=2))
    bad = np.zeros((4, 14))
    bad[1, 3] = np.nan
    with pytest.raises(ConfigError, match="NaN"):
        plan.add_chunk(0, bad)


def test_chunk_not_newer_than_the_newest_is_refused():
    plan = ChunkPlan(ChunkingConfig(n_action_steps=2))
    plan.add_chunk(5, np.zeros((4, 14)))
    with pytest.raises(ConfigError, match="not newer"):
        plan.add_chunk(5, np.zeros((4, 14)))


def test_n_action_steps_must_be_positive():
    with pytest.raises(ConfigError, match="n_action_steps"):
        ChunkingConfig(n_action_steps=0)
