"""The in-process episode loop: the deployed stages, wired without ROS.

:func:`run_episode` is the reference the ROS stack must reproduce step for step and the baseline
it is benchmarked against. It drives the very stages the nodes run
(:class:`~acorn.deploy.sim_stage.SimStage`, :class:`~acorn.deploy.policy_stage.PolicyStage`,
:class:`~acorn.deploy.noise_stage.NoiseStage`), in lockstep, handing each stage's outputs to the
next as the nodes' messages would go: the key/value payloads as text (the codec the nodes use),
every input of one observation in the order the sim publishes them, through a first-in first-out
queue. So per step: the policy answers the observation (a chunk when its plan needs one), the
noise stage perturbs the action with :func:`acorn.noise.perturb` (deterministic in (episode seed,
step)), and the sim stage executes it; a command the sim would refuse (a joint pushed past its
limit by the noise, a NaN) is not executed: the last valid command is held instead, and the step
records the reason.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from acorn.deploy.noise_stage import Command, NoiseStage, Plan
from acorn.deploy.policy_stage import PolicyStage, PolicyStageConfig
from acorn.deploy.runner import reset_policy
from acorn.deploy.sim_stage import SimStage, SimStageConfig
from acorn.deploy.stage_log import LogLevel
from acorn.errors import SimError
from acorn.noise import NoiseSpec
from acorn.payloads import ChunkSwitchMessage, NoiseEventMessage, PolicyStatus, SimStep, format_value
from acorn.sim import AlohaSim
from acorn.sim.constants import JOINT_NAMES

__all__ = ["EpisodeResult", "StageLoop", "StepRecord", "reset_policy", "run_episode"]


@dataclass(frozen=True)
class StepRecord:
    """One control step of an episode.

    Attributes:
        step: control step index (0 = the first action after reset).
        action: ``(14,)`` the policy's action [rad; grippers normalised].
        command: ``(14,)`` what the sim executed (noised, or the held command if refused).
        noise_activated / beta: the noise event; executed = (1 + beta) * action when activated.
        refused: why the noised command was refused (the held command ran), or None.
        reward: contact stage 0-4 after the step; success: reward reached 4.
        ee_positions: ``(2, 3)`` [m] end-effector positions after the step.
        inference_s: wall time the policy stage took to answer the observation [s].
    """

    step: int
    action: np.ndarray
    command: np.ndarray
    noise_activated: bool
    beta: float
    refused: str | None
    reward: int
    success: bool
    ee_positions: np.ndarray
    inference_s: float


@dataclass
class EpisodeResult:
    """An episode's outcome and its steps."""

    seed: int
    noise: str
    success: bool = False
    max_reward: int = 0
    steps: list[StepRecord] = field(default_factory=list)

    @property
    def num_steps(self) -> int:
        return len(self.steps)


#: One input of a stage, ready to be delivered.
Delivery = Callable[[], None]
#: Reorders the inputs of one observation (tests: the arrival orders DDS may produce).
Order = Callable[[list[Delivery]], Sequence[Delivery]]


def as_text(values: dict[str, object]) -> dict[str, str]:
    """Key/values as they travel (``acorn.payloads.format_value``) and a node reads them back."""
    return {key: format_value(value) for key, value in values.items()}


@dataclass
class _Step:
    """What one step collected on its way round."""

    action: np.ndarray | None = None
    inference_s: float = 0.0
    event: NoiseEventMessage | None = None


class StageLoop:
    """The sim, policy and noise stages of one lockstep stack, wired in-process.

    Each stage's outputs become the next stage's inputs through one first-in first-out queue, in
    the order the nodes publish them (:meth:`deliveries` lists the order an observation's inputs
    reach the policy stage; ``order`` may permute them, as tests do). ``lines`` holds every
    stage's log lines.
    """

    def __init__(self, sim: AlohaSim, policy: Any, noise_spec: NoiseSpec, *, order: Order | None = None) -> None:
        self.lines: list[tuple[LogLevel, str]] = []
        sink = lambda level, text: self.lines.append((level, text))  # noqa: E731
        self._queue: deque[Delivery] = deque()
        self._order = order
        self.sim = SimStage(sim, SimStageConfig(), _SimOut(self), sink)
        self.policy = PolicyStage(policy, PolicyStageConfig(task=sim.config.task), _PolicyOut(self), sink)
        self.noise = NoiseStage(noise_spec, _NoiseOut(self), sink)
        self.current = _Step()
        self.records: list[StepRecord] = []
        self._observation_step: SimStep | None = None  # the newest observation's SIM_STEP
        self._last_observation: Any = None

    def post(self, delivery: Delivery) -> None:
        self._queue.append(delivery)

    def drain(self) -> None:
        while self._queue:
            self._queue.popleft()()

    def deliveries(self, stamp_ns: int, observation: Any, step: SimStep) -> list[Delivery]:
        """The inputs one observation gives the policy and noise stages, in the sim's publish order."""
        values = as_text(step.values())
        qpos = np.asarray(observation.qpos, dtype=np.float64)
        qvel = np.asarray(observation.qvel, dtype=np.float64)
        out: list[Delivery] = [
            lambda: self.policy.clock(stamp_ns),
            lambda: self.policy.sim_step(values, stamp_ns),
            lambda: self.noise.sim_step(values, stamp_ns),
            lambda: self._timed(lambda: self.policy.joint_state(stamp_ns, qpos, qvel)),
        ]
        if observation.image is not None:
            image = observation.image
            out.append(lambda: self._timed(lambda: self.policy.image(stamp_ns, image)))
        return out

    def _timed(self, deliver: Delivery) -> None:
        started = time.perf_counter()
        deliver()
        self.current.inference_s += time.perf_counter() - started

    def close(self) -> None:
        self.policy.close()


class _SimOut:
    def __init__(self, loop: StageLoop) -> None:
        self.loop = loop

    def observation(self, stamp_ns: int, observation: Any, step: SimStep) -> None:
        loop = self.loop
        loop.current = _Step()
        loop._observation_step = step
        loop._last_observation = observation
        deliveries = loop.deliveries(stamp_ns, observation, step)
        for delivery in loop._order(deliveries) if loop._order is not None else deliveries:
            loop.post(delivery)

    def resend(self) -> None:  # lockstep in-process: every command arrives, nothing to re-send
        pass

    def episode_event(self, stamp_ns: int, values: dict[str, object]) -> None:
        text = as_text(values)
        self.loop.post(lambda: self.loop.policy.episode_event(text, stamp_ns))
        self.loop.post(lambda: self.loop.noise.episode_event(text))

    def executed(self, stamp_ns: int, command: np.ndarray) -> None:  # real time only
        raise AssertionError("the in-process loop runs in lockstep")

    def chunk_switch(self, stamp_ns: int, switch: ChunkSwitchMessage) -> None:  # real time only
        raise AssertionError("the in-process loop runs in lockstep")

    def frame(self, stamp_ns: int, image: np.ndarray) -> None:  # real time only
        raise AssertionError("the in-process loop runs in lockstep")


class _PolicyOut:
    def __init__(self, loop: StageLoop) -> None:
        self.loop = loop

    def action(self, stamp_ns: int, action: np.ndarray) -> None:
        self.loop.current.action = action
        command = Command(list(JOINT_NAMES), np.array(action, dtype=np.float64))
        self.loop.post(lambda: self.loop.noise.action(stamp_ns, command))

    def chunk(self, stamp_ns: int, actions: np.ndarray) -> None:
        pass

    def trajectory(self, stamp_ns: int, actions: np.ndarray) -> None:  # real time only
        raise AssertionError("the in-process loop runs in lockstep")

    def status(self, stamp_ns: int, status: PolicyStatus) -> None:
        pass


class _NoiseOut:
    def __init__(self, loop: StageLoop) -> None:
        self.loop = loop

    def command(self, stamp_ns: int, names: Sequence[str], command: np.ndarray) -> None:
        loop = self.loop
        loop.post(lambda: _execute(loop, stamp_ns, command))

    def event(self, stamp_ns: int, event: NoiseEventMessage) -> None:
        self.loop.current.event = event

    def trajectory(self, stamp_ns: int, plan: Plan, noised: np.ndarray | None) -> None:  # real time only
        raise AssertionError("the in-process loop runs in lockstep")


def _execute(loop: StageLoop, stamp_ns: int, command: np.ndarray) -> None:
    """The sim stage takes the command; the step is recorded from what came round."""
    taken = loop.current
    step = loop._observation_step
    assert taken.action is not None and taken.event is not None and step is not None  # the noise stage answered
    loop.sim.command(stamp_ns, command)
    executed, refused = loop.sim.held.copy(), loop.sim.last_refusal
    after, observation = loop._observation_step, loop._last_observation
    assert after is not None
    loop.records.append(StepRecord(
        step=step.step, action=taken.action, command=executed, noise_activated=taken.event.activated,
        beta=taken.event.beta, refused=refused, reward=after.reward, success=after.success,
        ee_positions=np.asarray(observation.ee_positions, dtype=np.float64).copy(), inference_s=taken.inference_s,
    ))


def run_episode(sim: AlohaSim, policy: Any, noise_spec: NoiseSpec, seed: int, *, order: Order | None = None) -> EpisodeResult:
    """Run one episode of ``policy`` in ``sim`` under ``noise_spec`` from ``seed``, through the stages.

    The sim seed and the noise seed are both ``seed``; the noise of step ``k`` is
    ``perturb(action, noise_spec, seed=seed, step=k)``. Runs until the sim says done
    (``max_steps`` or, with ``end_on_success``, success). ``order`` may permute the inputs of
    each observation (:meth:`StageLoop.deliveries`): the result must not change.
    """
    loop = StageLoop(sim, policy, noise_spec, order=order)
    try:
        loop.sim.reset(seed)
        loop.drain()
        if loop.sim.running:
            said = "; ".join(text for level, text in loop.lines if level != "info") or "no stage said why"
            raise SimError(f"episode of seed {seed} stalled after {len(loop.records)} steps: {said}")
        result = EpisodeResult(seed=seed, noise=noise_spec.name, steps=loop.records)
    finally:
        loop.close()
    for record in result.steps:
        result.max_reward = max(result.max_reward, record.reward)
        result.success = result.success or record.success
    return result
