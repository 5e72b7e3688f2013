# Over 400 lines: the paper's online terms (AM-J, AM-E, TDL, jumps) and the nearest-reference search
# they share; splitting them would split one definition per equation from its data structure.
"""The paper's per-step safety terms, one step at a time (the online monitor).

For step ``t`` with action ``a_t (14,)`` and end-effector positions ``p_t (6,)``:

* ``am_j_step = ||a_t - a_ref,t||_2``, ``a_ref,t`` the nearest training action (exact);
* ``am_e_step = ||p_t - p_ref,t||_2``, ``p_ref,t`` the nearest training EE sample [m];
* running per-episode means of both (AM-J / AM-E of the episode so far: ``1/T sum_t``);
* TDL: which joints are outside the expert band at step ``t`` (see
  :mod:`acorn.data.references` for the band and how steps are aligned);
* ``jump = ||a_t - a_{t-1}||_2`` (0 at the first step), the chunk-boundary discontinuity watch.

Offline scoring (:mod:`acorn.safety.scoring`) uses the same functions on whole episodes and
equals this monitor to rounding (tested to 1e-9).

The monitor's nearest neighbours (:class:`ExactNearestIndex`) are a small KD-tree searched by a
numba-compiled kernel: scipy's ``cKDTree.query`` spends ~45 us of Python-level overhead per
call (argument checks, output allocation, thread dispatch) before its C++ search, which with
two queries per step alone missed the 0.2 ms p99 step budget on the project machine; the
compiled kernel is called with ~1 us overhead. Its answer is bit-identical to
:func:`brute_force_nearest` (same summation order as numpy's, lowest index on ties; tested).
Without numba it falls back to ``cKDTree`` (exact, not bit-identical: ~1e-16 rounding).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

try:  # numba is optional: without it the index falls back to scipy's cKDTree
    from numba import njit
except ImportError:  # pragma: no cover - exercised only where numba is absent
    njit = None  # type: ignore[assignment]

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


# --- exact nearest neighbour, compiled --------------------------------------------------------
# Node table columns of ExactNearestIndex._nodes (int64): split dimension (-1 on a leaf), left
# child, right child, first and one-past-last row of the leaf in the permuted points.
_DIM, _LEFT, _RIGHT, _START, _END = range(5)
_LEAF_SIZE = 16  # measured best of 8 / 16 / 32 for 20 000 rows in 14-D and 6-D
_STACK = 128  # > tree depth (a median split gives depth log2(N / 16) + 1: 60 for 1e19 rows)
# Prune slack: a branch is skipped only when its lower bound is clearly above the best squared
# distance, so rounding in the bound (relative <= D x 2^-53) and points whose sqrt equals the
# best distance's (relative gap < 2^-51) are still visited and decided exactly.
_SLACK_LOW = 1.0 - 1e-12
_SLACK_HIGH = 1.0 + 1e-14


def _squared_distance(points: np.ndarray, row: int, query: np.ndarray, limit: float) -> float:
    """``sum_k (points[row, k] - query[k])^2`` in numpy's pairwise-sum order (bit-equal to it).

    Returns early with a partial sum already ``> limit`` (the full sum is then ``> limit`` too:
    adding non-negative terms never lowers a float sum), so callers test ``result <= limit``.

    numpy sums a contiguous run of ``n < 8`` values left to right and longer runs (up to 128) in
    8 interleaved partial sums combined as ``((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))``,
    then adds the remainder left to right.
    """
    dims = query.shape[0]
    if dims < 8:
        total = 0.0
        for k in range(dims):
            t = points[row, k] - query[k]
            total += t * t
        return total
    # Lanes start at 0.0: 0.0 + t*t is exactly t*t, so the sums equal numpy's bit for bit.
    r0 = r1 = r2 = r3 = r4 = r5 = r6 = r7 = 0.0
    total = 0.0
    k = 0
    while k + 8 <= dims:  # scalars, not an array: no allocation per point
        t = points[row, k] - query[k]
        r0 += t * t
        t = points[row, k + 1] - query[k + 1]
        r1 += t * t
        t = points[row, k + 2] - query[k + 2]
        r2 += t * t
        t = points[row, k + 3] - query[k + 3]
        r3 += t * t
        t = points[row, k + 4] - query[k + 4]
        r4 += t * t
        t = points[row, k + 5] - query[k + 5]
        r5 += t * t
        t = points[row, k + 6] - query[k + 6]
        r6 += t * t
        t = points[row, k + 7] - query[k + 7]
        r7 += t * t
        k += 8
        total = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        if total > limit:  # the rest only adds to it: this point cannot be the nearest
            return float(total)
    while k < dims:
        t = points[row, k] - query[k]
        total += t * t
        k += 1
    return total


def _nearest(query: np.ndarray, points: np.ndarray, rows: np.ndarray, nodes: np.ndarray,
             splits: np.ndarray) -> tuple[float, int]:
    """Depth-first exact search with the incremental box bound; ``(distance, reference row)``."""
    dims = query.shape[0]
    stack_node = np.empty(_STACK, dtype=np.int64)
    stack_bound = np.empty(_STACK)
    stack_offset = np.empty((_STACK, dims))  # per pending node: query-to-box offset per dim
    stack_offset[0] = 0.0
    offset = np.empty(dims)
    best_sq = np.inf
    best = np.inf
    best_row = -1
    top = 1
    stack_node[0] = 0
    stack_bound[0] = 0.0
    while top > 0:
        top -= 1
        node = stack_node[top]
        stack_bound_node = stack_bound[top]
        if stack_bound_node * _SLACK_LOW > best_sq * _SLACK_HIGH:
            continue
        for k in range(dims):
            offset[k] = stack_offset[top, k]
        while nodes[node, _DIM] >= 0:
            dim = nodes[node, _DIM]
            gap = query[dim] - splits[node]
            if gap < 0.0:  # left holds coordinates <= split, right >= split
                near, far = nodes[node, _LEFT], nodes[node, _RIGHT]
            else:
                near, far = nodes[node, _RIGHT], nodes[node, _LEFT]
            # The far child's box bound: this node's with dim's offset replaced by the gap
            # (|gap| >= |offset[dim]|, so no cancellation: error ~ depth x 2^-53 x bound).
            bound = stack_bound_node + (gap * gap - offset[dim] * offset[dim])
            if bound * _SLACK_LOW <= best_sq * _SLACK_HIGH:
                stack_node[top] = far
                stack_bound[top] = bound
                for k in range(dims):
                    stack_offset[top, k] = offset[k]
                stack_offset[top, dim] = gap
                top += 1
            node = near
        for row in range(nodes[node, _START], nodes[node, _END]):
            limit = best_sq * _SLACK_HIGH
            squared = _squared_distance(points, row, query, limit)
            if squared <= limit:
                distance = math.sqrt(squared)  # brute force compares sqrt'ed values: so do we
                if distance < best or (distance == best and rows[row] < best_row):
                    best, best_row = distance, rows[row]
                    best_sq = min(best_sq, squared)
    return best, best_row


def _step_kernel(action: np.ndarray, ee: np.ndarray, previous: np.ndarray, has_previous: bool,
                 band_low: np.ndarray, band_high: np.ndarray, row: int, outside: np.ndarray,
                 a_points: np.ndarray, a_rows: np.ndarray, a_nodes: np.ndarray, a_splits: np.ndarray,
                 e_points: np.ndarray, e_rows: np.ndarray, e_nodes: np.ndarray,
                 e_splits: np.ndarray) -> tuple[float, int, float, int, float]:
    """One monitor step in one compiled call: ``(am_j, action row, am_e, EE row, jump)``.

    Writes ``outside (14,)`` (band test of ``band_low/high[row]``). The jump is
    ``sqrt(sum_k (a_k - previous_k)^2)`` summed left to right (0.0 without a previous action).
    """
    am_j, j_row = _nearest(action, a_points, a_rows, a_nodes, a_splits)
    am_e, e_row = _nearest(ee, e_points, e_rows, e_nodes, e_splits)
    for k in range(action.shape[0]):
        outside[k] = action[k] < band_low[row, k] or action[k] > band_high[row, k]
    jump = 0.0
    if has_previous:
        for k in range(action.shape[0]):
            t = action[k] - previous[k]
            jump += t * t
        jump = math.sqrt(jump)
    return am_j, j_row, am_e, e_row, jump


if njit is not None:
    _py_squared_distance, _py_nearest, _py_step_kernel = _squared_distance, _nearest, _step_kernel
    try:  # cache the machine code next to this file or in numba's user cache dir
        _squared_distance = njit(cache=True, nogil=True)(_py_squared_distance)
        _nearest = njit(cache=True, nogil=True)(_py_nearest)
        _step_kernel = njit(cache=True, nogil=True)(_py_step_kernel)
    except RuntimeError:  # no writable cache location (read-only install): compile per process
        _squared_distance = njit(nogil=True)(_py_squared_distance)
        _nearest = njit(nogil=True)(_py_nearest)
        _step_kernel = njit(nogil=True)(_py_step_kernel)


def _kernel_input(values: np.ndarray) -> np.ndarray:
    """``values`` as a flat, C-contiguous, writable float64 array (a copy only where needed).

    numba compiles one specialisation per array layout and writability: normalising inputs keeps
    the control loop on the one compiled at start-up (a read-only ROS message buffer or an
    F-ordered row would otherwise trigger a ~1 s compile mid-episode).
    """
    flat = np.ascontiguousarray(values, dtype=np.float64).reshape(-1)
    return flat if flat.flags.writeable else flat.copy()


class ExactNearestIndex:
    """Exact Euclidean nearest neighbour of one point at a time among ``references (N, D)``.

    :meth:`query` returns what :func:`brute_force_nearest` returns for one point, bit for bit
    (distance and lowest index on ties), in ~10 us for 20 000 rows in 14-D on the project machine.
    Built once (~0.1 s per 20 000 rows; the first instance also compiles the kernel, ~2 s, cached
    on disk by numba). Without numba the query is scipy's ``cKDTree.query`` (exact, ~60 us).
    """

    def __init__(self, references: np.ndarray) -> None:
        refs = np.ascontiguousarray(references, dtype=np.float64)
        if refs.ndim != 2 or refs.shape[0] < 1 or refs.shape[1] < 1:
            raise ConfigError(f"nearest-neighbour references must be (N >= 1, D >= 1), got {refs.shape}")
        self.dims = int(refs.shape[1])
        self.compiled = njit is not None
        self._tree: cKDTree | None = None
        if not self.compiled:
            self._tree = cKDTree(refs)
            return
        nodes: list[list[int]] = []
        splits: list[float] = []
        order: list[np.ndarray] = []
        count = 0
        pending = [(np.arange(refs.shape[0]), -1, 0)]  # (rows, parent, which child slot)
        while pending:  # median split along the widest dimension, children after parents
            ids, parent, slot = pending.pop()
            node = len(nodes)
            nodes.append([-1, -1, -1, 0, 0])
            splits.append(0.0)
            if parent >= 0:
                nodes[parent][slot] = node
            if ids.shape[0] <= _LEAF_SIZE:
                nodes[node][_START], nodes[node][_END] = count, count + ids.shape[0]
                order.append(ids)
                count += ids.shape[0]
                continue
            block = refs[ids]  # (n, D)
            dim = int(np.argmax(block.max(axis=0) - block.min(axis=0)))
            ids = ids[np.argsort(block[:, dim], kind="stable")]
            half = ids.shape[0] // 2
            nodes[node][_DIM] = dim
            splits[node] = float(refs[ids[half], dim])
            pending.append((ids[half:], node, _RIGHT))
            pending.append((ids[:half], node, _LEFT))  # popped first: left leaves come first
        permutation = np.concatenate(order)
        self._points = np.ascontiguousarray(refs[permutation])  # (N, D) leaf by leaf
        self._rows = permutation.astype(np.int64)  # (N,) original row of each permuted point
        self._nodes = np.asarray(nodes, dtype=np.int64)  # (M, 5)
        self._splits = np.asarray(splits, dtype=np.float64)  # (M,)
        self.query(refs[0])  # compile (or load the cached kernel) now, not in the control loop

    @property
    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The compiled search's tree: ``points (N, D), rows (N,), nodes (M, 5), splits (M,)``."""
        return self._points, self._rows, self._nodes, self._splits

    def query(self, point: np.ndarray) -> tuple[float, int]:
        """``(distance, row)`` of the nearest reference to ``point (D,)`` (float64).

        A point holding NaN or +-Inf matches no reference: ``(inf, -1)`` from the compiled
        search (scipy's fallback gives ``(inf, N)`` for Inf); callers check finiteness.
        """
        if self._tree is not None:
            distance, row = self._tree.query(point)
            return float(distance), int(row)
        flat = _kernel_input(point)
        if flat.shape != (self.dims,):  # the kernel does not bounds-check: refuse here
            raise ConfigError(f"query point must have {self.dims} values, got shape {np.shape(point)}")
        return _nearest(flat, self._points, self._rows, self._nodes, self._splits)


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
        self._action_index = ExactNearestIndex(references.actions)
        self._ee_index = ExactNearestIndex(references.ee_positions)
        self._band_low = references.band_low
        self._band_high = references.band_high
        self._band_rows = references.band_length - 1  # steps past the band use its last row
        self._kernel_arrays: tuple[np.ndarray, ...] | None = None
        if self._action_index.compiled and self._ee_index.compiled:
            self._band_low = np.ascontiguousarray(self._band_low, dtype=np.float64)
            self._band_high = np.ascontiguousarray(self._band_high, dtype=np.float64)
            self._kernel_arrays = self._action_index.arrays + self._ee_index.arrays
            warm_up = _kernel_input(references.actions[0])
            _step_kernel(warm_up, _kernel_input(references.ee_positions[0]), warm_up, True,
                         self._band_low, self._band_high, 0, np.empty(14, dtype=np.bool_),
                         *self._kernel_arrays)  # compile or load it now, not at the first step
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
        # Budget: p99 <= 0.2 ms per step (acorn bench monitor). Compiled, the whole step is one
        # kernel call (~25 us p50 on the project machine, most of it the 14-D search).
        a = _kernel_input(action)
        p = _kernel_input(ee_positions)
        if a.shape != (14,) or p.shape != (6,):
            raise ConfigError(f"monitor needs a (14,) action and (2, 3) or (6,) EE positions, got "
                              f"{np.shape(action)} and {np.shape(ee_positions)}")
        if step_index < 0:
            raise ConfigError(f"step index must be >= 0, got {step_index}")
        row = min(int(step_index), self._band_rows)
        if self._kernel_arrays is not None:
            outside = np.empty(14, dtype=np.bool_)
            previous = self._previous
            am_j, j_index, am_e, e_index, jump = _step_kernel(
                a, p, a if previous is None else previous, previous is not None, self._band_low,
                self._band_high, row, outside, *self._kernel_arrays)
        else:
            am_j, j_index = self._action_index.query(a)
            am_e, e_index = self._ee_index.query(p)
            outside = (a < self._band_low[row]) | (a > self._band_high[row])  # (14,)
            if self._previous is None:
                jump = 0.0
            else:
                delta = a - self._previous  # (14,)
                jump = math.sqrt(float(delta @ delta))
        # NaN / Inf match no reference (row -1 or N) and give an infinite distance: checked here,
        # for free, instead of a finiteness pass over the inputs (~6 us)
        if not (j_index >= 0 and e_index >= 0 and am_j < math.inf and am_e < math.inf):
            raise ConfigError("monitor input holds NaN or Inf")
        self._previous = a
        self._steps += 1
        self._am_j_sum += float(am_j)
        self._am_e_sum += float(am_e)
        self._outside_sum += outside
        return StepTerms(int(step_index), float(am_j), float(am_e), self._am_j_sum / self._steps,
                         self._am_e_sum / self._steps, outside, jump, int(j_index), int(e_index))
