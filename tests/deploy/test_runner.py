import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest

from acorn.deploy.runner import LockstepRunner, RealtimeRunner, chunking_for
from acorn.errors import ConfigError


class FakeChunkPolicy:
    """Chunk t predicted from observation value v: row i = v + i (all 14 entries)."""

    def __init__(self, chunk_size: int = 10, n_action_steps: int = 4, delay_s: float = 0.0) -> None:
        self.config = SimpleNamespace(chunk_size=chunk_size, n_action_steps=n_action_steps,
                                      temporal_ensemble_coeff=None)
        self.delay_s = delay_s
        self.calls: list[float] = []
        self.resets = 0
        self.release = threading.Event()
        self.release.set()

    def reset(self) -> None:
        self.resets += 1

    def predict_action_chunk(self, observation: float) -> np.ndarray:
        self.release.wait(5.0)
        self.calls.append(observation)
        time.sleep(self.delay_s)
        rows = observation + np.arange(self.config.chunk_size, dtype=float)  # (k,)
        return np.repeat(rows[:, None], 14, axis=1)  # (k, 14)


class FakeExpert:
    chunk_size = 6

    def __init__(self) -> None:
        self.seeds: list[int | None] = []

    def reset(self, seed: int | None = None) -> None:
        self.seeds.append(seed)

    def select_action(self, observation: float) -> np.ndarray:
        return np.full(14, observation)

    def predict_action_chunk(self, observation: float) -> np.ndarray:
        return np.repeat((observation + np.arange(self.chunk_size, dtype=float))[:, None], 14, axis=1)


def test_lockstep_runner_answers_every_step_and_replans_every_n_action_steps():
    policy = FakeChunkPolicy(chunk_size=10, n_action_steps=4)
    runner = LockstepRunner(policy)
    actions = [runner.step(float(100 * t), t).action for t in range(9)]
    assert policy.calls == [0.0, 400.0, 800.0]
    assert [a[0] for a in actions] == [0, 1, 2, 3, 400, 401, 402, 403, 800]


def test_lockstep_runner_reports_a_new_chunk_only_when_computed():
    runner = LockstepRunner(FakeChunkPolicy(chunk_size=10, n_action_steps=4))
    counts = [len(runner.step(float(t), t).chunks) for t in range(5)]
    assert counts == [1, 0, 0, 0, 1]


def test_lockstep_runner_with_ensembling_predicts_every_step():
    policy = FakeChunkPolicy(chunk_size=5, n_action_steps=5)
    runner = LockstepRunner(policy, temporal_ensemble_coeff=0.0)
    actions = [runner.step(float(t), t).action[0] for t in range(3)]
    # step 2 averages chunk0 row2 (=2), chunk1 row1 (=2), chunk2 row0 (=2); all equal here
    assert policy.calls == [0.0, 1.0, 2.0]
    assert actions == [0.0, 1.0, 2.0]


def test_reset_passes_the_seed_to_a_policy_that_takes_one():
    expert = FakeExpert()
    runner = LockstepRunner(expert)
    runner.reset(seed=42)
    assert expert.seeds == [42]
    assert runner.step(3.0, 0).action[0] == 3.0


def test_ensembling_a_single_action_policy_is_refused():
    with pytest.raises(ConfigError, match="temporal_ensemble_coeff"):
        chunking_for(FakeExpert(), 0.01)


def test_realtime_runner_returns_at_once_while_inference_runs():
    policy = FakeChunkPolicy(chunk_size=20, n_action_steps=20, delay_s=0.0)
    policy.release.clear()  # hold the worker inside predict_action_chunk
    runner = RealtimeRunner(policy, initial_latency_s=0.06)
    try:
        start = time.perf_counter()
        result = runner.step(0.0, 0)
        assert time.perf_counter() - start < 0.05
        assert result.action is None  # nothing planned yet
        policy.release.set()
        assert runner.wait_idle(2.0)
        result = runner.step(0.0, 1)  # the chunk from step 0 landed: row 1 is step 1's
        assert result.action is not None and result.action[0] == 1.0
        assert [chunk.anchor_step for chunk in result.chunks] == [0]
    finally:
        runner.close()


def test_realtime_runner_requests_the_next_chunk_ahead_of_the_end_of_the_current_one():
    policy = FakeChunkPolicy(chunk_size=20, n_action_steps=10)
    runner = RealtimeRunner(policy, initial_latency_s=0.06, margin_steps=1)  # lead = 3 + 1 steps
    try:
        runner.step(0.0, 0)
        runner.wait_idle(2.0)
        requested_at = None
        for t in range(1, 10):
            runner.step(float(t), t)
            runner.wait_idle(2.0)
            if len(policy.calls) == 2 and requested_at is None:
                requested_at = t
        lead = runner.scheduler.lead_steps()
        assert requested_at is not None and 10 - 1 - requested_at <= lead
        assert requested_at < 9  # before the queue (n_action_steps=10) ran out
    finally:
        runner.close()


def test_realtime_runner_with_a_fixed_threshold_asks_when_that_many_steps_are_left():
    policy = FakeChunkPolicy(chunk_size=20, n_action_steps=10)
    runner = RealtimeRunner(policy, initial_latency_s=5.0, replan_threshold=3)  # latency ignored
    try:
        runner.step(0.0, 0)
        runner.wait_idle(2.0)
        for t in range(1, 10):
            runner.step(float(t), t)
            runner.wait_idle(2.0)
            if len(policy.calls) == 2:
                break
        assert t == 6  # at step 6 three planned steps are left (7, 8, 9)
    finally:
        runner.close()


def test_realtime_runner_never_stalls_when_inference_is_slower_than_a_step():
    policy = FakeChunkPolicy(chunk_size=50, n_action_steps=25, delay_s=0.1)
    runner = RealtimeRunner(policy, initial_latency_s=0.1)
    try:
        runner.step(0.0, 0)
        runner.wait_idle(2.0)
        missing = []
        for t in range(1, 60):  # 50 Hz for 1.2 s with 100 ms inferences
            time.sleep(0.02)
            if runner.step(float(1000 * t), t).action is None:
                missing.append(t)
        assert missing == []
        assert len(policy.calls) >= 3
    finally:
        runner.close()


def test_realtime_runner_drops_a_chunk_computed_before_an_episode_reset():
    policy = FakeChunkPolicy(chunk_size=10, n_action_steps=10)
    policy.release.clear()
    runner = RealtimeRunner(policy)
    try:
        runner.step(7.0, 0)  # starts a prediction for the old episode
        time.sleep(0.02)
        runner.reset(seed=1)
        policy.release.set()
        assert runner.wait_idle(2.0)
        result = runner.step(0.0, 0)
        assert result.chunks == [] and result.action is None
        assert policy.resets == 1
    finally:
        runner.close()


def test_realtime_runner_reraises_an_inference_error_in_the_caller():
    class Failing(FakeChunkPolicy):
        def predict_action_chunk(self, observation: float) -> np.ndarray:
            raise ValueError("broken weights")

    runner = RealtimeRunner(Failing())
    try:
        runner.step(0.0, 0)
        runner.wait_idle(2.0)
        with pytest.raises(RuntimeError, match="broken weights"):
            runner.step(0.0, 1)
    finally:
        runner.close()


def test_realtime_act_gives_planned_actions_for_steps_without_an_observation():
    policy = FakeChunkPolicy(chunk_size=20, n_action_steps=20)
    runner = RealtimeRunner(policy, initial_latency_s=0.02)
    try:
        runner.offer(5.0, 0)
        assert runner.wait_idle(2.0)
        actions = [runner.act(t).action[0] for t in range(1, 4)]  # frames of steps 1-3 lost
        assert actions == [6.0, 7.0, 8.0]
        assert policy.calls == [5.0]
    finally:
        runner.close()


def test_single_action_policy_runs_select_action_in_lockstep_and_whole_chunks_in_realtime():
    lockstep = LockstepRunner(FakeExpert())
    assert lockstep.step(3.0, 0).chunks[0].actions.shape == (1, 14)
    runner = RealtimeRunner(FakeExpert(), initial_latency_s=0.02)
    try:
        runner.offer(10.0, 0)
        assert runner.wait_idle(2.0)
        result = runner.act(2)
        assert result.action is not None and result.action[0] == 12.0  # row 2 of the 6-row chunk
    finally:
        runner.close()


class SlowResetPolicy(FakeChunkPolicy):
    """Resets slowly (the expert plans its episode in reset)."""

    def reset(self) -> None:
        time.sleep(0.3)
        super().reset()


def test_realtime_runner_keeps_an_observation_offered_while_the_policy_resets():
    policy = SlowResetPolicy(chunk_size=20, n_action_steps=10)
    runner = RealtimeRunner(policy, initial_latency_s=0.02)
    try:
        runner.reset(seed=1)
        time.sleep(0.05)  # the worker is inside reset now
        runner.offer(5.0, 0)  # the episode's only observation so far
        assert runner.wait_idle(3.0)
        assert policy.calls == [5.0] and policy.resets == 1
        assert runner.act(0).action is not None
    finally:
        runner.close()
