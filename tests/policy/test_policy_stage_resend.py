"""The lockstep policy stage answers a re-sent observation again, from its cache.

The sim re-sends the observation it waits on every ``resend_period``; the action answering it
may have been published before the noise node's subscription matched (lost for good on a
volatile topic), so the stage sends the same action again, without a new inference. A CI run
once stalled at the first step of an episode for want of this.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import torch

from acorn.deploy.policy_stage import PolicyStage, PolicyStageConfig
from acorn.expert import ExpertPolicy
from acorn.payloads import EpisodeEvent, PolicyStatus, SimStep
from acorn.policy.modeling_act import ACTPolicy
from acorn.policy.rollout import as_text
from acorn.policy.runtime import ACTRuntime
from acorn.sim.constants import DT_NS

START_NS = 10 * DT_NS
SIZE = 64


class Counted:
    """A policy whose inferences (select_action / predict_action_chunk calls) are counted."""

    def __init__(self, policy: Any) -> None:
        self.policy = policy
        self.inferences = 0
        if hasattr(policy, "config"):
            self.config = policy.config

    def reset(self) -> None:
        self.policy.reset()

    def select_action(self, observation: Any) -> Any:
        self.inferences += 1
        return self.policy.select_action(observation)

    def predict_action_chunk(self, observation: Any) -> Any:
        self.inferences += 1
        return self.policy.predict_action_chunk(observation)


@pytest.fixture
def make_policy(make_config: Any, stats: Any) -> Any:
    """``make_policy("expert")``: one action a step, every step infers; ``"act"``: a tiny ACT with
    n_action_steps 4, whose steps 1-3 of a chunk are answered from the plan."""

    def make(kind: str) -> Counted:
        if kind == "expert":
            return Counted(ExpertPolicy())
        torch.manual_seed(0)
        return Counted(ACTRuntime(ACTPolicy(make_config(n_action_steps=4), stats)))

    return make


class Outputs:
    def __init__(self) -> None:
        self.actions: list[tuple[int, np.ndarray]] = []
        self.statuses: list[int] = []

    def action(self, stamp_ns: int, action: np.ndarray) -> None:
        self.actions.append((stamp_ns, np.array(action)))

    def chunk(self, stamp_ns: int, actions: np.ndarray) -> None:
        pass

    def trajectory(self, stamp_ns: int, actions: np.ndarray) -> None:
        raise AssertionError("lockstep sends no trajectory")

    def status(self, stamp_ns: int, status: PolicyStatus) -> None:
        self.statuses.append(stamp_ns)


def observe(stage: PolicyStage, step: int) -> int:
    """The sim's messages of one step, as it publishes them (a re-send is the same call again)."""
    stamp = START_NS + step * DT_NS
    stage.sim_step(as_text(SimStep(episode_id=0, step=step, reward=0, success=False, done=False, image=True).values()), stamp)
    rng = np.random.default_rng(step)
    stage.joint_state(stamp, rng.normal(scale=0.1, size=14), np.zeros(14))
    stage.image(stamp, rng.integers(0, 255, size=(SIZE, SIZE, 3), dtype=np.uint8))
    return stamp


def started(policy: Counted) -> tuple[PolicyStage, Outputs]:
    outputs = Outputs()
    stage = PolicyStage(policy, PolicyStageConfig(), outputs, lambda level, text: None)
    stage.episode_event(as_text(EpisodeEvent(event="start", episode_id=0, seed=3).values()), START_NS)
    return stage, outputs


@pytest.mark.parametrize("kind", ["expert", "act"])
def test_a_re_sent_observation_of_the_answered_step_gets_the_same_action_again_without_inference(make_policy: Any, kind: str) -> None:
    policy = make_policy(kind)
    stage, outputs = started(policy)
    first = observe(stage, 0)
    assert [stamp for stamp, _ in outputs.actions] == [first] and policy.inferences == 1
    for _ in range(2):  # the sim waited resend_period twice: its command never came
        observe(stage, 0)
    assert [stamp for stamp, _ in outputs.actions] == [first] * 3
    assert all(np.array_equal(action, outputs.actions[0][1]) for _, action in outputs.actions)
    assert policy.inferences == 1 and stage.repeated_answers == 2
    assert outputs.statuses == [first]  # the step's status went out once


@pytest.mark.parametrize("kind", ["expert", "act"])
def test_re_sent_steps_are_answered_as_when_nothing_is_re_sent(make_policy: Any, kind: str) -> None:
    policy, reference_policy = make_policy(kind), make_policy(kind)
    stage, outputs = started(policy)
    reference, reference_outputs = started(reference_policy)
    for step in range(6):
        observe(stage, step)
        observe(stage, step)  # each step re-sent once
        observe(reference, step)
    answered = dict(outputs.actions)
    assert all(np.array_equal(action, answered[stamp]) for stamp, action in outputs.actions)
    assert len(outputs.actions) == 12 and stage.repeated_answers == 6
    assert sorted(answered) == [stamp for stamp, _ in reference_outputs.actions]
    for stamp, action in reference_outputs.actions:
        np.testing.assert_array_equal(answered[stamp], action)
    assert policy.inferences == reference_policy.inferences


def test_an_older_observation_arriving_late_is_not_answered_again(make_policy: Any) -> None:
    stage, outputs = started(make_policy("expert"))
    observe(stage, 0)
    observe(stage, 1)
    observe(stage, 0)  # a stale duplicate: the sim waits on step 1, not 0
    assert [stamp for stamp, _ in outputs.actions] == [START_NS, START_NS + DT_NS]
    assert stage.repeated_answers == 0


def test_a_new_episode_forgets_the_last_answer(make_policy: Any) -> None:
    stage, outputs = started(make_policy("expert"))
    observe(stage, 0)
    stage.episode_event(as_text(EpisodeEvent(event="start", episode_id=1, seed=4).values()), START_NS + 100 * DT_NS)
    stage.joint_state(START_NS, np.zeros(14), np.zeros(14))  # the old episode's step, re-sent late
    assert len(outputs.actions) == 1 and stage.repeated_answers == 0


class RealtimeOutputs(Outputs):
    def trajectory(self, stamp_ns: int, actions: np.ndarray) -> None:
        pass


def test_in_real_time_a_late_observation_still_records_the_planned_action_of_its_step(make_policy: Any) -> None:
    """The sim executes its plan whatever an observation's age; the step's record (the action
    topic the monitor records as a_t) holds the planned action, not nothing: without it one late
    observation made the whole episode's bag incomplete (seen in acorn bench realtime under load)."""
    policy = make_policy("act")
    outputs = RealtimeOutputs()
    stage = PolicyStage(policy, PolicyStageConfig(mode="realtime", max_observation_age_s=0.05), outputs,
                        lambda level, text: None)
    try:
        stage.episode_event(as_text(EpisodeEvent(event="start", episode_id=0, seed=3).values()), START_NS)
        observe(stage, 0)
        assert stage._runner.wait_idle(10.0)  # type: ignore[union-attr]  # the first chunk landed
        observe(stage, 1)
        assert stage._runner.wait_idle(10.0)  # type: ignore[union-attr]  # (a chunk step 1 asked for, landed)
        answered, inferences = len(outputs.actions), policy.inferences
        stage.clock(START_NS + 10 * DT_NS)  # the sim is 0.2 s ahead: step 2's observation comes 160 ms late
        late = observe(stage, 2)
        assert stage._runner.wait_idle(10.0)  # type: ignore[union-attr]
        assert stage.gate.stale_count == 1 and policy.inferences == inferences  # the late frame started nothing
        assert len(outputs.actions) == answered + 1 and outputs.actions[-1][0] == late
        assert not np.array_equal(outputs.actions[-1][1], outputs.actions[-2][1])  # row 2 of the chunk, not a hold
    finally:
        stage.close()


def test_in_real_time_the_last_observation_handled_after_the_end_event_still_records_its_action(make_policy: Any) -> None:
    """The end event travels on its own topic; when the executor serves it before the joint state
    of the episode's last executed step, that step still gets its planned action (the bag of such
    an episode was incomplete: seen once in 30 episodes of acorn bench realtime under load)."""
    outputs = RealtimeOutputs()
    stage = PolicyStage(make_policy("act"), PolicyStageConfig(mode="realtime"), outputs, lambda level, text: None)
    try:
        stage.episode_event(as_text(EpisodeEvent(event="start", episode_id=0, seed=3).values()), START_NS)
        observe(stage, 0)
        assert stage._runner.wait_idle(10.0)  # type: ignore[union-attr]  # the first chunk landed
        observe(stage, 1)
        last, terminal = START_NS + 2 * DT_NS, START_NS + 3 * DT_NS
        stage.episode_event(as_text(EpisodeEvent(event="end", episode_id=0, seed=3).values()), terminal)
        observe(stage, 2)  # the last executed step's observation, served after the end
        stage.sim_step(as_text(SimStep(episode_id=0, step=3, reward=0, success=False, done=True, image=True).values()), terminal)
        stage.joint_state(terminal, np.zeros(14), np.zeros(14))  # the terminal observation: no action
        assert [stamp for stamp, _ in outputs.actions] == [START_NS + DT_NS, last]  # step 0: before the first chunk
        assert outputs.statuses[-1] == last
        stage.joint_state(START_NS + 9 * DT_NS, np.zeros(14), np.zeros(14))  # after the end: nobody's step
        assert len(outputs.actions) == 2
    finally:
        stage.close()
