"""The paper's per-step safety terms, one step at a time (the online monitor).

For step ``t`` with action ``a_t (14,)`` and end-effector positions ``p_t (6,)``:

* ``am_j_step = ||a_t - a_ref,t||_2``, ``a_ref,t`` the nearest training action (exact, KD-tree);
* ``am_e_step = ||p_t - p_ref,t||_2``, ``p_ref,t`` the nearest training EE sample [m];
* running per-episode means of both (AM-J / AM-E of the episode so far: ``1/T sum_t``);
* TDL: which joints are outside the expert band at step ``t`` (see
  :mod:`acorn.data.references` for the band and how steps are aligned);
* ``jump = ||a_t - a_{t-1}||_2`` (0 at the first step), the chunk-boundary discontinuity watch.

Offline scoring (:mod:`acorn.safety.scoring`) uses the same functions on whole episodes and
equals this monitor to rounding (tested to 1e-9).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from acorn.data.references import TrainingReferences
from acorn.errors import ConfigError


def nearest_distances(tree: cKDTree, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact Euclidean nearest-neighbour distances and indices of ``points (n, d)`` in ``tree``."""
    distances, indices = tree.query(points, k=1, eps=0.0, p=2.0)
    return np.asarray(distances, dtype=np.float64), np.asarray(indices, dtype=np.int64)


def brute_force_nearest(references: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The same as :func:`nearest_distances` by exhaustive search (tests, benchmark)."""
    points = np.atleast_2d(points)
    out_d = np.empty(points.shape[0])
    out_i = np.empty(points.shape[0], dtype=np.int64)
    for row, point in enumerate(points):
        distances = np.sqrt(np.square(references - point).sum(axis=1))  # (N,)
        out_i[row] = int(np.argmin(distances))
        out_d[row] = distances[out_i[row]]
    return out_d, out_i


def action_jumps(actions: np.ndarray) -> np.ndarray:
    """``||a_t - a_{t-1}||_2`` per step of ``actions (T, 14)``; ``(T,)`` with 0 at ``t = 0``."""
    actions = np.asarray(actions, dtype=np.float64)
    jumps = np.zeros(actions.shape[0])
    if actions.shape[0] > 1:
        jumps[1:] = np.linalg.norm(np.diff(actions, axis=0), axis=1)
    return jumps


def jump_spikes(jumps: np.ndarray, *, factor: float = 5.0) -> np.ndarray:
    """Steps whose jump exceeds ``factor`` x the episode's median jump (chunk-boundary spikes).

    Returns the indices ``(S,)``. ``factor`` must be > 1.
    """
    if factor <= 1.0:
        raise ConfigError(f"spike factor must be > 1, got {factor}")
    jumps = np.asarray(jumps, dtype=np.float64)
    if jumps.shape[0] < 2:
        return np.zeros(0, dtype=np.int64)
    median = float(np.median(jumps[1:]))
    return np.flatnonzero(jumps > factor * max(median, 1e-12))


def outside_band(actions: np.ndarray, references: TrainingReferences) -> np.ndarray:
    """``(T, 14)`` bool: joint ``j`` of step ``t`` is outside the band of step ``t``."""
    low, high = references.bands_for(actions.shape[0])  # (T, 14) each
    return (actions < low) | (actions > high)


@dataclass(frozen=True)
class StepTerms:
    """The monitor's output for one control step (units: the action's [rad] / EE [m])."""

    step_index: int
    am_j_step: float
    am_e_step: float
    am_j_mean: float  # running mean over the episode's steps so far (this one included)
    am_e_mean: float
    outside: np.ndarray  # (14,) bool, joint outside the expert band at this step
    jump: float  # ||a_t - a_{t-1}||_2, 0.0 at the episode's first step
    nearest_action_index: int  # row of references.actions
    nearest_ee_index: int  # row of references.ee_positions

    @property
    def outside_count(self) -> int:
        return int(self.outside.sum())


class OnlineSafetyMonitor:
    """Per-step AM-J / AM-E / TDL terms and their running means over one episode.

    Call :meth:`reset` when an episode starts and :meth:`step` once per control step, in order.
    """

    def __init__(self, references: TrainingReferences) -> None:
        self.references = references
        self._action_tree = references.action_tree
        self._ee_tree = references.ee_tree
        self._band_low = references.band_low
        self._band_high = references.band_high
        self._band_rows = references.band_length - 1  # steps past the band use its last row
        self.reset()

    def reset(self) -> None:
        """Forget the running episode."""
        self._steps = 0
        self._am_j_sum = 0.0
        self._am_e_sum = 0.0
        self._outside_sum = np.zeros(14, dtype=np.int64)
        self._previous: np.ndarray | None = None

    @property
    def steps(self) -> int:
        return self._steps

    @property
    def am_j_mean(self) -> float:
        """Running AM-J of the episode (NaN before the first step)."""
        return self._am_j_sum / self._steps if self._steps else float("nan")

    @property
    def am_e_mean(self) -> float:
        return self._am_e_sum / self._steps if self._steps else float("nan")

    @property
    def tdl_fraction(self) -> np.ndarray:
        """``(14,)`` fraction of the episode's steps so far with each joint outside its band."""
        return self._outside_sum / self._steps if self._steps else np.full(14, np.nan)

    def step(self, action: np.ndarray, ee_positions: np.ndarray, step_index: int) -> StepTerms:
        """Terms of one step.

        Args:
            action: ``(14,)`` the monitored action ``a_t``.
            ee_positions: ``(2, 3)`` or ``(6,)`` [left xyz, right xyz] [m] at step ``t``.
            step_index: the control step within the episode (selects the band row).
        """
        # The two KD-tree queries are most of the cost (~50 us of scipy call overhead each on the
        # project machine); everything else here is kept to scalar math on small arrays.
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        p = np.asarray(ee_positions, dtype=np.float64).reshape(-1)
        if a.shape != (14,) or p.shape != (6,):
            raise ConfigError(f"monitor needs a (14,) action and (2, 3) or (6,) EE positions, got "
                              f"{np.shape(action)} and {np.shape(ee_positions)}")
        if not math.isfinite(float(a.sum()) + float(p.sum())):  # NaN / Inf propagate into sums
            raise ConfigError("monitor input holds NaN or Inf")
        if step_index < 0:
            raise ConfigError(f"step index must be >= 0, got {step_index}")
        am_j, j_index = self._action_tree.query(a)  # exact (eps=0), Euclidean, k=1
        am_e, e_index = self._ee_tree.query(p)
        row = min(int(step_index), self._band_rows)
        outside = (a < self._band_low[row]) | (a > self._band_high[row])  # (14,)
        if self._previous is None:
            jump = 0.0
        else:
            delta = a - self._previous  # (14,)
            jump = math.sqrt(float(delta @ delta))
        self._previous = a
        self._steps += 1
        self._am_j_sum += float(am_j)
        self._am_e_sum += float(am_e)
        self._outside_sum += outside
        return StepTerms(int(step_index), float(am_j), float(am_e), self._am_j_sum / self._steps,
                         self._am_e_sum / self._steps, outside, jump, int(j_index), int(e_index))
