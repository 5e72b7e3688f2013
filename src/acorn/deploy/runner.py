"""Running a policy at the control rate: lockstep (synchronous) and real time (worker thread).

Both runners take one observation per control step and return that step's action, built from
chunks by a :class:`~acorn.deploy.chunking.ChunkPlan`.

* :class:`LockstepRunner` predicts a chunk synchronously whenever the plan needs one, so a run is
  a pure function of the observations (what the lockstep ROS stack and the in-process loop share).
* :class:`RealtimeRunner` never blocks the caller on inference: a worker thread predicts the next
  chunk from the newest observation while the current chunk is being executed, asked early
  enough (by the measured latency) that the new chunk lands before the old one runs out. Offering
  observations (:meth:`RealtimeRunner.offer`) and taking actions (:meth:`RealtimeRunner.act`) are
  separate, so every control step gets its planned action even when its camera frame is lost.
"""

from __future__ import annotations

import inspect
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from acorn.deploy.chunking import ChunkingConfig, ChunkPlan
from acorn.deploy.replanning import ReplanScheduler
from acorn.errors import ConfigError
from acorn.sim.constants import DT


def reset_policy(policy: Any, seed: int | None) -> None:
    """``policy.reset()``, passing ``seed`` when the policy takes one (the scripted expert)."""
    try:
        takes_seed = "seed" in inspect.signature(policy.reset).parameters
    except (TypeError, ValueError):
        takes_seed = False
    if takes_seed:
        policy.reset(seed=seed)
    else:
        policy.reset()


class Policy(Protocol):
    """What the runners need of a policy (acorn.policy's contract)."""

    def reset(self) -> None: ...

    def select_action(self, observation: Any) -> np.ndarray: ...


@dataclass(frozen=True)
class Chunk:
    """A predicted chunk: ``actions`` ``(k, 14)`` for steps ``anchor_step ...``.

    ``latency_s`` is the wall time the prediction took [s].
    """

    anchor_step: int
    actions: np.ndarray
    latency_s: float


@dataclass
class StepResult:
    """What a runner produced for one observation.

    Attributes:
        action: ``(14,)`` action for the step, or None when no chunk covers it yet (real time,
            first chunk of an episode still being computed).
        chunks: chunks that became available during this call (publish them).
        queue_depth: actions still planned after this step.
        inference_latency_s: latency of the newest finished prediction [s] (nan before any).
    """

    action: np.ndarray | None
    chunks: list[Chunk] = field(default_factory=list)
    queue_depth: int = 0
    inference_latency_s: float = math.nan


def chunking_for(
    policy: object, temporal_ensemble_coeff: float | None, *, realtime: bool = False
) -> tuple[ChunkingConfig, bool]:
    """The chunking of ``policy`` and whether it predicts chunks.

    A policy with a ``config`` holding ``n_action_steps`` (ACT, ours or LeRobot's) is run through
    ``predict_action_chunk``; ``temporal_ensemble_coeff`` overrides the config's own (None keeps
    it) and ensembling replans every step. Any other policy (the scripted expert) is run in
    lockstep through ``select_action``, one-row chunks, so it behaves exactly as in the
    in-process loop; in real time a one-row chunk would land after its step, so such a policy
    is run through its ``predict_action_chunk`` (if it has one), executing whole chunks.
    """
    config = getattr(policy, "config", None)
    n_action_steps = getattr(config, "n_action_steps", None)
    if n_action_steps is None and realtime and hasattr(policy, "predict_action_chunk"):
        if temporal_ensemble_coeff is not None:
            return ChunkingConfig(n_action_steps=1, temporal_ensemble_coeff=temporal_ensemble_coeff), True
        return ChunkingConfig(n_action_steps=int(getattr(policy, "chunk_size", 1_000_000))), True
    if n_action_steps is None or not hasattr(policy, "predict_action_chunk"):
        if temporal_ensemble_coeff is not None:
            raise ConfigError(
                f"temporal_ensemble_coeff={temporal_ensemble_coeff} needs a chunking policy (ACT); "
                f"{type(policy).__name__} predicts one action at a time"
            )
        return ChunkingConfig(n_action_steps=1), False
    coeff = temporal_ensemble_coeff
    if coeff is None:
        coeff = getattr(config, "temporal_ensemble_coeff", None)
    return ChunkingConfig(n_action_steps=1 if coeff is not None else int(n_action_steps),
                          temporal_ensemble_coeff=coeff), True


def _predictor(policy: Any, chunked: bool) -> Callable[[Any], np.ndarray]:
    if chunked:
        predict = policy.predict_action_chunk
        return lambda observation: _as_chunk(predict(observation))
    select = policy.select_action
    return lambda observation: _as_chunk(select(observation))[:1]


def _as_chunk(value: Any) -> np.ndarray:
    if hasattr(value, "detach"):  # a torch tensor
        value = value.detach().cpu().numpy()
    array = np.asarray(value, dtype=np.float64)
    if array.ndim == 1:
        array = array[None]  # (1, D)
    elif array.ndim == 3 and array.shape[0] == 1:
        array = array[0]  # (1, k, D) -> (k, D)
    return array


class LockstepRunner:
    """Synchronous chunked inference: deterministic, may take an inference's time per call."""

    def __init__(self, policy: object, *, temporal_ensemble_coeff: float | None = None) -> None:
        self.policy = policy
        config, chunked = chunking_for(policy, temporal_ensemble_coeff)
        self.plan = ChunkPlan(config)
        self._predict = _predictor(policy, chunked)
        self._latency_s = math.nan

    def reset(self, seed: int | None = None) -> None:
        """Start an episode: empty the plan and reset the policy."""
        self.plan.reset()
        reset_policy(self.policy, seed)

    def step(self, observation: Any, step: int) -> StepResult:
        """The action for ``observation`` taken at episode step ``step``."""
        chunks = []
        if self.plan.needs_chunk(step):
            start = time.perf_counter()
            actions = self._predict(observation)  # (k, 14)
            self._latency_s = time.perf_counter() - start
            self.plan.add_chunk(step, actions)
            chunks.append(Chunk(step, actions, self._latency_s))
        action = self.plan.action_for(step)
        return StepResult(action, chunks, self.plan.remaining(step), self._latency_s)

    def close(self) -> None:
        """Nothing to stop (symmetry with :class:`RealtimeRunner`)."""


class RealtimeRunner:
    """Chunked inference in a worker thread; :meth:`step` returns at once.

    A new chunk is requested from the newest observation when the plan has no more than
    ``replan_threshold`` actions left (None: automatic, ``ceil(p99 latency / period) +
    margin_steps`` from the measured latencies, ``initial_latency_s`` before the first; see
    :class:`~acorn.deploy.replanning.ReplanScheduler`), or at every step when ensembling. A chunk lands some
    steps after its anchor; the plan skips its past rows. Results of an episode that was reset
    meanwhile are discarded.
    """

    def __init__(
        self,
        policy: object,
        *,
        temporal_ensemble_coeff: float | None = None,
        initial_latency_s: float = 0.2,
        margin_steps: int = 2,
        replan_threshold: int | None = None,
        period_s: float = DT,
    ) -> None:
        self.policy = policy
        config, chunked = chunking_for(policy, temporal_ensemble_coeff, realtime=True)
        self.plan = ChunkPlan(config)
        self._predict = _predictor(policy, chunked)
        self.scheduler = ReplanScheduler(
            threshold_steps=replan_threshold, initial_latency_s=initial_latency_s, margin_steps=margin_steps,
            period_s=period_s,
        )
        self._latency_s = math.nan
        self._condition = threading.Condition()
        self._generation = 0
        self._job: tuple[int, int, Any] | None = None  # (generation, step, observation)
        self._reset_seed: tuple[int | None] | None = None  # pending policy reset
        self._busy = False
        self._predicting = False  # a prediction is running (not only a policy reset)
        self._results: list[tuple[int, Chunk]] = []
        self._error: BaseException | None = None
        self._closed = False
        self._thread = threading.Thread(target=self._work, name="acorn-inference", daemon=True)
        self._thread.start()

    def reset(self, seed: int | None = None) -> None:
        """Start an episode: empty the plan; the worker resets the policy before its next job."""
        with self._condition:
            self._generation += 1
            self._job = None
            self._results.clear()
            self._reset_seed = (seed,)
            self._condition.notify_all()
        self.plan.reset()

    def step(self, observation: Any, step: int) -> StepResult:
        """:meth:`offer` the observation of ``step``, then :meth:`act` for it.

        Raises:
            RuntimeError: if the worker's last prediction failed (re-raised here, once).
        """
        chunks = self.offer(observation, step)
        result = self.act(step)
        result.chunks[:0] = chunks
        return result

    def offer(self, observation: Any, step: int) -> list[Chunk]:
        """Hand over the newest complete observation (of ``step``); a prediction from it starts
        if the worker is idle and the plan needs a chunk. Returns chunks that landed meanwhile.

        Raises:
            RuntimeError: if the worker's last prediction failed (re-raised here, once).
        """
        chunks = self._collect()
        if self._wants_chunk(step):
            with self._condition:
                # A queued job not yet started is replaced by this newer observation; one is
                # queued also while the worker resets the policy (the expert plans its episode
                # there), so the episode's first observation is not dropped.
                if not self._predicting:
                    self._job = (self._generation, step, observation)
                    self._condition.notify_all()
        return chunks

    def act(self, step: int) -> StepResult:
        """The action for ``step`` from the chunks available now (no observation needed: a step
        whose camera frame was lost still gets its planned action).

        Raises:
            RuntimeError: if the worker's last prediction failed (re-raised here, once).
        """
        chunks = self._collect()
        action = self.plan.action_for(step)
        return StepResult(action, chunks, self.plan.remaining(step), self._latency_s)

    def wait_idle(self, timeout_s: float) -> bool:
        """Block until no prediction is queued or running (tests, shutdown); True if idle."""
        deadline = time.monotonic() + timeout_s
        with self._condition:
            while self._busy or self._job is not None:
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._condition.wait(left)
        return True

    def close(self) -> None:
        """Stop the worker (waits for a running prediction to finish, at most 5 s)."""
        with self._condition:
            self._closed = True
            self._job = None
            self._condition.notify_all()
        self._thread.join(timeout=5.0)

    def _wants_chunk(self, step: int) -> bool:
        if self.plan.config.ensembling or self.plan.newest_anchor is None:
            return True
        return self.scheduler.wants_chunk(self.plan.remaining(step))

    def _collect(self) -> list[Chunk]:
        with self._condition:
            error, self._error = self._error, None
            results, self._results = self._results, []
            generation = self._generation
        if error is not None:
            raise RuntimeError(f"policy inference failed in the worker thread: {error!r}") from error
        chunks = []
        for result_generation, chunk in results:
            if result_generation != generation:
                continue
            self.scheduler.record(chunk.latency_s)
            newest = self.plan.newest_anchor
            if newest is not None and chunk.anchor_step <= newest:
                continue
            self.plan.add_chunk(chunk.anchor_step, chunk.actions)
            self._latency_s = chunk.latency_s
            chunks.append(chunk)
        return chunks

    def _work(self) -> None:
        while True:
            with self._condition:
                while not self._closed and self._job is None and self._reset_seed is None:
                    self._condition.wait()
                if self._closed:
                    return
                reset_seed, self._reset_seed = self._reset_seed, None
                job, self._job = self._job, None
                self._busy = True
            try:
                if reset_seed is not None:
                    reset_policy(self.policy, reset_seed[0])
                with self._condition:
                    if job is None and self._job is not None and self._job[0] == self._generation:
                        job, self._job = self._job, None  # queued while the policy was resetting
                    self._predicting = job is not None
                if job is not None:
                    generation, step, observation = job
                    start = time.perf_counter()
                    actions = self._predict(observation)  # (k, 14)
                    latency = time.perf_counter() - start
                    with self._condition:
                        self._results.append((generation, Chunk(step, actions, latency)))
            except Exception as error:  # noqa: BLE001 - handed to the caller's thread
                with self._condition:
                    self._error = error
            finally:
                with self._condition:
                    self._busy = False
                    self._predicting = False
                    self._condition.notify_all()
