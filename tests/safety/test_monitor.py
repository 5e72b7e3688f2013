"""OnlineSafetyMonitor: exact nearest neighbours, running means, TDL flags, jumps."""

from __future__ import annotations

import numpy as np
import pytest

from acorn.errors import ConfigError
from acorn.safety import (
    OnlineSafetyMonitor,
    TrainingReferences,
    action_jumps,
    brute_force_nearest,
    jump_spikes,
    nearest_distances,
)
from acorn.safety.monitor import ExactNearestIndex

needs_numba = pytest.mark.skipif(not ExactNearestIndex(np.zeros((1, 2))).compiled,
                                 reason="numba absent: the index is cKDTree (exact, not bit-equal)")


def test_kd_tree_equals_brute_force(references: TrainingReferences) -> None:
    rng = np.random.default_rng(1)
    queries = rng.normal(0.0, 0.3, (200, 14))
    tree_d, tree_i = nearest_distances(references.action_tree, queries)
    brute_d, brute_i = brute_force_nearest(references.actions, queries)
    np.testing.assert_allclose(tree_d, brute_d, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(tree_i, brute_i)


def _random_walks(rng: np.random.Generator, rows: int, dims: int) -> np.ndarray:
    return np.cumsum(rng.normal(0.0, 0.02, (rows, dims)), axis=0)  # (rows, dims)


@needs_numba
@pytest.mark.parametrize("dims", [3, 6, 14, 20])  # < 8 (sequential sum), 8-15, >= 16 summation
def test_exact_index_is_bit_equal_to_brute_force(dims: int) -> None:
    rng = np.random.default_rng(dims)
    references = _random_walks(rng, 3000, dims)
    queries = references[rng.integers(0, 3000, 300)] + rng.normal(0.0, 0.05, (300, dims))
    index = ExactNearestIndex(references)
    found = [index.query(q) for q in queries]
    brute_d, brute_i = brute_force_nearest(references, queries)
    np.testing.assert_array_equal(np.array([d for d, _ in found]), brute_d)  # bit for bit
    np.testing.assert_array_equal(np.array([i for _, i in found]), brute_i)


def test_exact_index_finds_far_away_points_exactly() -> None:
    rng = np.random.default_rng(3)
    references = _random_walks(rng, 2000, 14)
    queries = rng.normal(0.0, 5.0, (50, 14))  # far outside the data: the whole tree is searched
    index = ExactNearestIndex(references)
    brute_d, brute_i = brute_force_nearest(references, queries)
    for q, (d, i) in enumerate(index.query(point) for point in queries):
        assert i == brute_i[q] and d == pytest.approx(brute_d[q], abs=1e-12)


@needs_numba
def test_exact_index_breaks_ties_on_the_lowest_row_like_argmin() -> None:
    references = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [1.0, 0.0]] * 10)  # (40, 2)
    index = ExactNearestIndex(references)
    assert index.query(np.zeros(2)) == (1.0, 0)  # rows 0-3 (and their copies) all at distance 1
    assert index.query(np.array([0.9, 0.0]))[1] == 0  # rows 0 and 3 equal: the lower one


@needs_numba
def test_exact_index_matches_nothing_for_nan_or_inf() -> None:
    index = ExactNearestIndex(np.eye(3))
    assert index.query(np.array([np.nan, 0.0, 0.0]))[1] == -1
    assert index.query(np.array([0.0, np.inf, 0.0]))[1] == -1


def test_exact_index_without_numba_falls_back_to_ckdtree_exactly(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr("acorn.safety.monitor.njit", None)
    rng = np.random.default_rng(4)
    references = _random_walks(rng, 500, 6)
    index = ExactNearestIndex(references)
    point = references[123] + 0.01
    brute_d, brute_i = brute_force_nearest(references, point)
    distance, row = index.query(point)
    assert not index.compiled and row == brute_i[0] and distance == pytest.approx(brute_d[0], abs=1e-12)


def test_monitor_without_numba_gives_the_same_terms(references: TrainingReferences,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(7)
    steps = [(rng.normal(0, 0.2, 14), rng.normal(0, 0.2, 6), t) for t in range(6)]
    compiled = OnlineSafetyMonitor(references)
    monkeypatch.setattr("acorn.safety.monitor.njit", None)
    fallback = OnlineSafetyMonitor(references)
    for action, ee, t in steps:
        a, b = compiled.step(action, ee, t), fallback.step(action, ee, t)
        assert (a.nearest_action_index, a.nearest_ee_index) == (b.nearest_action_index, b.nearest_ee_index)
        assert a.am_j_step == pytest.approx(b.am_j_step, abs=1e-12)
        assert a.jump == pytest.approx(b.jump, abs=1e-12)
        np.testing.assert_array_equal(a.outside, b.outside)


def test_monitor_accepts_read_only_and_strided_inputs(references: TrainingReferences) -> None:
    monitor = OnlineSafetyMonitor(references)
    action = np.asfortranarray(np.tile(references.actions[4], (3, 1)))[1]  # (14,) strided view
    ee = references.ee_positions[4].copy()
    ee.flags.writeable = False
    terms = monitor.step(action, ee, 0)
    assert terms.am_j_step == 0.0 and terms.nearest_ee_index == 4


def test_exact_index_rejects_references_that_are_not_a_matrix() -> None:
    with pytest.raises(ConfigError, match=r"references must be \(N >= 1, D >= 1\)"):
        ExactNearestIndex(np.zeros(5))


@needs_numba
def test_exact_index_rejects_a_point_of_the_wrong_dimension() -> None:
    with pytest.raises(ConfigError, match="must have 3 values"):
        ExactNearestIndex(np.eye(3)).query(np.zeros(4))


def test_step_terms_are_the_nearest_distances(references: TrainingReferences) -> None:
    monitor = OnlineSafetyMonitor(references)
    action = references.actions[17] + 0.05
    ee = references.ee_positions[3].reshape(2, 3) + 0.01
    terms = monitor.step(action, ee, 0)
    brute_j, _ = brute_force_nearest(references.actions, action)
    brute_e, _ = brute_force_nearest(references.ee_positions, ee.reshape(6))
    assert terms.am_j_step == pytest.approx(brute_j[0], abs=1e-12)
    assert terms.am_e_step == pytest.approx(brute_e[0], abs=1e-12)


def test_a_training_action_has_zero_am_j(references: TrainingReferences) -> None:
    terms = OnlineSafetyMonitor(references).step(references.actions[5], references.ee_positions[5], 0)
    assert terms.am_j_step == 0.0 and terms.am_e_step == 0.0


def test_running_means_average_the_steps_so_far(references: TrainingReferences) -> None:
    monitor = OnlineSafetyMonitor(references)
    rng = np.random.default_rng(2)
    steps = [monitor.step(rng.normal(0, 0.2, 14), rng.normal(0, 0.2, 6), t) for t in range(5)]
    assert steps[-1].am_j_mean == pytest.approx(np.mean([s.am_j_step for s in steps]), abs=1e-12)
    assert steps[2].am_e_mean == pytest.approx(np.mean([s.am_e_step for s in steps[:3]]), abs=1e-12)


def test_reset_starts_a_new_episode(references: TrainingReferences) -> None:
    monitor = OnlineSafetyMonitor(references)
    monitor.step(np.ones(14), np.ones(6), 0)
    monitor.reset()
    assert monitor.steps == 0 and np.isnan(monitor.am_j_mean)
    assert monitor.step(np.zeros(14), np.zeros(6), 0).jump == 0.0


def test_tdl_flags_exactly_the_joints_outside_the_band(references: TrainingReferences) -> None:
    action = references.band_mean[7].copy()
    action[2] = references.band_high[7, 2] + 0.1
    action[9] = references.band_low[7, 9] - 0.1
    terms = OnlineSafetyMonitor(references).step(action, np.zeros(6), 7)
    assert np.flatnonzero(terms.outside).tolist() == [2, 9]
    assert terms.outside_count == 2


def test_jump_is_the_step_to_step_distance(references: TrainingReferences) -> None:
    monitor = OnlineSafetyMonitor(references)
    assert monitor.step(np.zeros(14), np.zeros(6), 0).jump == 0.0
    assert monitor.step(np.full(14, 0.5), np.zeros(6), 1).jump == pytest.approx(0.5 * np.sqrt(14))


def test_wrong_shapes_and_nan_are_rejected(references: TrainingReferences) -> None:
    monitor = OnlineSafetyMonitor(references)
    with pytest.raises(ConfigError, match=r"\(14,\) action"):
        monitor.step(np.zeros(7), np.zeros(6), 0)
    with pytest.raises(ConfigError, match="NaN"):
        monitor.step(np.full(14, np.nan), np.zeros(6), 0)
    with pytest.raises(ConfigError, match="NaN or Inf"):
        monitor.step(np.zeros(14), np.array([0.0, 0.0, np.inf, 0.0, 0.0, 0.0]), 0)
    assert monitor.steps == 0  # a rejected step changes nothing


def test_action_jumps_and_spikes_find_a_chunk_boundary() -> None:
    actions = np.cumsum(np.full((20, 14), 0.01), axis=0)
    actions[10:] += 0.5  # a discontinuity between step 9 and 10
    jumps = action_jumps(actions)
    assert jumps[0] == 0.0 and jumps.shape == (20,)
    assert jump_spikes(jumps).tolist() == [10]
