"""From predicted action chunks to one action per control step (ACT's queue and ensembling).

A chunk is anchored at the step index of the observation it was predicted from: chunk row ``i``
is the action for step ``anchor + i``. Two ways to turn chunks into the action of step ``t``:

* **Queue** (ACT's ``n_action_steps``): the newest chunk that covers ``t`` gives row
  ``t - anchor``. In lockstep a new chunk is requested every ``n_action_steps`` steps, which is
  exactly LeRobot's action queue. In real time a chunk lands some steps after its anchor; the rows
  already in the past are skipped, and an older chunk is used past ``n_action_steps`` (up to its
  length ``k``) while the next one is still being computed, so the robot never stalls.
* **Temporal ensembling** (ACT, weights ``exp(-m * i)``): the action of step ``t`` is the
  weighted mean of every chunk's prediction for ``t``, ``i = 0`` being the *oldest* prediction
  (LeRobot's convention: ``m > 0`` trusts older predictions more). When a chunk is predicted
  every step this equals LeRobot's online ``ACTTemporalEnsembler``; the tests check it against an
  offline computation and a port of LeRobot's update rule.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from acorn.errors import ConfigError


@dataclass(frozen=True)
class ChunkingConfig:
    """How chunks become actions.

    Attributes:
        n_action_steps: rows executed from one chunk before a new one is requested (queue mode;
            a chunk shorter than this is replanned at its end).
        temporal_ensemble_coeff: ``m`` of the weights ``exp(-m * i)``; None for queue mode.
            Ensembling requests a chunk at every step.
    """

    n_action_steps: int
    temporal_ensemble_coeff: float | None = None

    def __post_init__(self) -> None:
        value = self.n_action_steps
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ConfigError(f"n_action_steps must be a positive integer, got {value!r}")
        m = self.temporal_ensemble_coeff
        if m is not None and (isinstance(m, bool) or not math.isfinite(m)):
            raise ConfigError(f"temporal_ensemble_coeff must be a finite number or None, got {m!r}")

    @property
    def ensembling(self) -> bool:
        """True when actions are temporally ensembled."""
        return self.temporal_ensemble_coeff is not None


class ChunkPlan:
    """The chunks predicted so far in an episode and the action they give for each step."""

    def __init__(self, config: ChunkingConfig) -> None:
        self.config = config
        # anchor step -> (k, D) chunk, oldest first; chunks that cannot cover a future step are
        # pruned, so this holds at most k chunks (k = the chunks' length).
        self._chunks: OrderedDict[int, np.ndarray] = OrderedDict()

    def reset(self) -> None:
        """Forget every chunk (episode start)."""
        self._chunks.clear()

    def add_chunk(self, anchor_step: int, chunk: np.ndarray) -> None:
        """Add a chunk predicted from the observation of step ``anchor_step``.

        Raises:
            ConfigError: if ``chunk`` is not a non-empty ``(k, D)`` array of finite numbers with
                the same ``D`` as the chunks before it, or its anchor is not newer than the
                newest chunk's.
        """
        array = np.asarray(chunk, dtype=np.float64)
        if array.ndim != 2 or array.shape[0] < 1:
            raise ConfigError(f"a chunk must have shape (k, action_dim) with k >= 1, got {array.shape}")
        if self._chunks and array.shape[1] != next(iter(self._chunks.values())).shape[1]:
            raise ConfigError(
                f"chunk action_dim {array.shape[1]} differs from the earlier chunks' "
                f"{next(iter(self._chunks.values())).shape[1]}"
            )
        if not np.isfinite(array).all():
            raise ConfigError(f"the chunk anchored at step {anchor_step} holds NaN or Inf")
        if self._chunks and anchor_step <= next(reversed(self._chunks)):
            raise ConfigError(
                f"chunk anchored at step {anchor_step} is not newer than the newest chunk "
                f"(step {next(reversed(self._chunks))})"
            )
        self._chunks[anchor_step] = array

    def needs_chunk(self, step: int) -> bool:
        """Whether a new chunk is due at ``step`` (lockstep replanning rule)."""
        if self.config.ensembling or not self._chunks:
            return True
        newest, chunk = next(reversed(self._chunks.items()))
        return step >= newest + min(self.config.n_action_steps, len(chunk))

    def remaining(self, step: int) -> int:
        """Actions still planned after ``step`` (the queue depth once ``step``'s is taken).

        Queue mode counts the newest chunk's rows up to ``n_action_steps``; ensembling counts up
        to the end of the newest chunk.
        """
        if not self._chunks:
            return 0
        newest, chunk = next(reversed(self._chunks.items()))
        horizon = len(chunk) if self.config.ensembling else min(self.config.n_action_steps, len(chunk))
        return max(0, newest + horizon - 1 - step)

    def action_for(self, step: int) -> np.ndarray | None:
        """The ``(D,)`` action for ``step``, or None if no chunk covers it."""
        self._prune(step)
        covering = [
            (anchor, chunk) for anchor, chunk in self._chunks.items() if anchor <= step < anchor + len(chunk)
        ]
        if not covering:
            return None
        if not self.config.ensembling:
            anchor, chunk = covering[-1]
            return np.array(chunk[step - anchor], dtype=np.float64)
        m = float(self.config.temporal_ensemble_coeff)  # type: ignore[arg-type]
        weights = np.exp(-m * np.arange(len(covering)))  # (n,), i = 0 is the oldest prediction
        rows = np.stack([chunk[step - anchor] for anchor, chunk in covering])  # (n, D)
        return np.asarray((weights[:, None] * rows).sum(axis=0) / weights.sum(), dtype=np.float64)  # (D,)

    def _prune(self, step: int) -> None:
        # Drop chunks that end before ``step``; a newer chunk never covers less, so the scan can
        # stop at the first that still covers (chunks of one policy share their length).
        while self._chunks:
            anchor, chunk = next(iter(self._chunks.items()))
            if anchor + len(chunk) > step:
                break
            del self._chunks[anchor]

    @property
    def newest_anchor(self) -> int | None:
        """Anchor step of the newest chunk, or None."""
        return next(reversed(self._chunks)) if self._chunks else None
