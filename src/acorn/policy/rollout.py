"""The bare in-process episode loop: policy -> noise -> sim, no ROS.

:func:`run_episode` is the reference the ROS stack must reproduce step for step and the
baseline it is benchmarked against: per step it asks the policy for an action, perturbs it
with :func:`acorn.noise.perturb` (deterministic in (episode seed, step)), and sends it to the
sim. A command the sim would refuse (a joint pushed past its limit by the noise, a NaN) is
not sent: the last valid command is held instead, as the sim bridge does, and the step
records the reason.
"""

from __future__ import annotations

import inspect
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from acorn.noise import NoiseSpec, perturb
from acorn.sim import TransferCubeSim, validate_command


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
        inference_s: wall time of the policy call [s].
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


def reset_policy(policy: Any, seed: int | None) -> None:
    """``policy.reset()``, passing ``seed`` when the policy takes one (the scripted expert).

    The one reset of both loops: the in-process rollout and the nodes' runner (acorn.deploy.runner)."""
    try:
        takes_seed = "seed" in inspect.signature(policy.reset).parameters
    except (TypeError, ValueError):
        takes_seed = False
    if takes_seed:
        policy.reset(seed=seed)
    else:
        policy.reset()


def run_episode(sim: TransferCubeSim, policy: Any, noise_spec: NoiseSpec, seed: int) -> EpisodeResult:
    """Run one episode of ``policy`` in ``sim`` under ``noise_spec`` from ``seed``.

    The sim seed and the noise seed are both ``seed``; the noise of step ``k`` is
    ``perturb(action, noise_spec, seed=seed, step=k)``. Runs until the sim says done
    (``max_steps`` or, with ``end_on_success``, success).
    """
    observation = sim.reset(seed)
    reset_policy(policy, seed)
    held = np.asarray(observation.qpos, dtype=np.float64).copy()  # (14,) before any command
    result = EpisodeResult(seed=seed, noise=noise_spec.name)
    step = 0
    while True:
        start = time.perf_counter()
        action = np.asarray(policy.select_action(observation), dtype=np.float64).reshape(-1)  # (14,)
        inference_s = time.perf_counter() - start
        noised, event = perturb(action, noise_spec, seed=seed, step=step)
        refused = validate_command(noised)
        command = held if refused is not None else noised
        held = command
        outcome = sim.step(command)
        observation = outcome.observation
        result.steps.append(
            StepRecord(
                step=step, action=action, command=command.copy(), noise_activated=event.activated,
                beta=event.beta, refused=refused, reward=int(outcome.reward), success=bool(outcome.success),
                ee_positions=np.asarray(observation.ee_positions, dtype=np.float64).copy(), inference_s=inference_s,
            )
        )
        result.max_reward = max(result.max_reward, int(outcome.reward))
        result.success = result.success or bool(outcome.success)
        step += 1
        if outcome.done:
            return result
