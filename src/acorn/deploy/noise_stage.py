"""The noise stage: what noise_injector_node does, without ROS.

The paper's Gaussian action noise between the policy and the sim. Each policy action becomes a
command (same stamp) plus one noise event (episode id, step, preset, p, sigma, activated, beta),
so bags show exactly what was injected. The perturbation is ``acorn.noise.perturb(action, spec,
seed=episode seed, step=k)``, where k is the control step of the observation the action answers.
k and the episode come from the sim's SIM_STEP payload with the action's stamp and the seed from
the episode's start event, so the result depends only on (seed, k), never on timing: an action
that arrives before the sim-step or episode-start payload it needs waits in a small buffer until
they arrive.

Lockstep self-healing: a command published before the sim's subscription matched the node's
publisher (DDS discovery is not instantaneous) is lost for good on a volatile topic. So when the
sim re-sends an observation already answered (a SIM_STEP with a known stamp), or the policy
answers one again, the cached command goes out again; the noise event does not.

Real time: the policy streams plans (stamped with the observation of step a, point k for step
a + k); each point is perturbed with the noise of its own step, ``acorn.noise.perturb_points``
(= ``perturb`` of (seed, a + k)), and the plan goes on to the sim, which executes it at its own
rate. A step's noise is thus the same in both modes. Actions are not forwarded (the sim publishes
the command it executed); the noise event of step k goes out when its SIM_STEP arrives (the
terminal step has none, as in lockstep, where it gets no action).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol, TypeVar

import numpy as np

from acorn.deploy.modes import MODES
from acorn.deploy.parameters import ParameterSpec, Validator, one_of
from acorn.deploy.scheduling import NICE_PARAMETER, SCHEDULER_PARAMETER
from acorn.deploy.stage_log import Log, Throttle
from acorn.errors import ConfigError
from acorn.noise import NOISE_PRESETS, NoiseEvent, NoiseSpec, draw_event, perturb, perturb_points
from acorn.payloads import EpisodeEvent, NoiseEventMessage, PayloadError, SimStep
from acorn.robot.parameters import robot_parameters
from acorn.sim.constants import JOINT_NAMES

PRESETS = (*NOISE_PRESETS, NoiseSpec.CUSTOM)
UNSET = -1.0
#: How many stamps / episodes / waiting actions are remembered.
STAMP_MEMORY = 4096
EPISODE_MEMORY = 64
PENDING_LIMIT = 256

K = TypeVar("K")
V = TypeVar("V")


def _unset_or(low: float, high: float | None) -> Validator:
    def check(value: object) -> str | None:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f"{value!r} is not a number"
        if value == UNSET:
            return None
        if not (value >= low and (high is None or value <= high)):  # also refuses NaN
            bounds = f"[{low}, {high}]" if high is not None else f">= {low}"
            return f"{value!r} must be {bounds} (or {UNSET} for unset)"
        return None

    return check


#: noise_injector_node's parameters.
PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec(
        "mode", "lockstep", "lockstep (per-step actions to COMMAND) or realtime (plans to COMMAND_TRAJECTORY)",
        one_of(*MODES),
    ),
    ParameterSpec("preset", "none", f"noise level: {', '.join(PRESETS)}", one_of(*PRESETS)),
    ParameterSpec("p", UNSET, "custom: activation probability per step in [0, 1]", _unset_or(0.0, 1.0)),
    ParameterSpec("sigma", UNSET, "custom: std of beta (a = (1 + beta) a_gt), >= 0", _unset_or(0.0, None)),
    ParameterSpec(
        "interface", "stack",
        "stack: the stack's own topics (mode lockstep or realtime); robot: the policy's plans from plan_topic, "
        "perturbed, to controller_topic, runs from the policy's run events (acorn.robot.run_noise)",
        one_of("stack", "robot"),
    ),
    *robot_parameters("plan_topic", "controller_topic", "joint_map"),
    NICE_PARAMETER,
    SCHEDULER_PARAMETER,
)


def noise_spec_from_parameters(preset: str, p: float, sigma: float) -> NoiseSpec:
    """The NoiseSpec the parameters describe; ConfigError names what is inconsistent."""
    if preset == NoiseSpec.CUSTOM:
        if p == UNSET or sigma == UNSET:
            raise ConfigError("preset 'custom' needs both parameters p and sigma")
        return NoiseSpec.custom(p, sigma)
    if p != UNSET or sigma != UNSET:
        raise ConfigError(f"parameters p and sigma apply only to preset 'custom', not to {preset!r}")
    return NoiseSpec.parse(preset)


@dataclass(frozen=True)
class Plan:
    """A plan as received: joint names, its points ``(14,)`` each, and the message it came in
    (forwarded with its points replaced, so names, stamp and times go on as received)."""

    names: Sequence[str]
    points: Sequence[np.ndarray]
    original: object


@dataclass(frozen=True)
class Command:
    """An action as received: joint names (may be empty) and positions."""

    names: Sequence[str]
    positions: np.ndarray


class NoiseOutputs(Protocol):
    """Where the noise stage's results go."""

    def command(self, stamp_ns: int, names: Sequence[str], command: np.ndarray) -> None:
        """The noised command answering the observation stamped ``stamp_ns``."""

    def event(self, stamp_ns: int, event: NoiseEventMessage) -> None:
        """The noise event of one step."""

    def trajectory(self, stamp_ns: int, plan: Plan, noised: np.ndarray | None) -> None:
        """Real time: the plan with its points noised ``(k, 14)``, or None to forward it unchanged."""


def _remember(table: OrderedDict[K, V], key: K, value: V, limit: int) -> None:
    table[key] = value
    table.move_to_end(key)
    while len(table) > limit:
        table.popitem(last=False)


class NoiseStage:
    """See the module docstring."""

    def __init__(self, spec: NoiseSpec, outputs: NoiseOutputs, log: Log, *, realtime: bool = False) -> None:
        self.spec = spec
        self._outputs = outputs
        self._log = log
        self._throttle = Throttle(5.0)
        self._realtime = realtime
        self._steps: OrderedDict[int, tuple[int, int]] = OrderedDict()  # stamp -> (episode, step)
        self._seeds: OrderedDict[int, int] = OrderedDict()  # episode -> seed
        self._pending: OrderedDict[int, Command | Plan] = OrderedDict()  # stamp -> action or plan
        self._done: OrderedDict[int, tuple[Sequence[str], np.ndarray]] = OrderedDict()  # stamp -> command sent
        self._pending_events: list[int] = []  # realtime: stamps whose noise event waits for the seed
        self.duplicates = 0
        self.republished = 0

    def sim_step(self, values: Mapping[str, str], stamp_ns: int) -> None:
        try:
            sim_step = SimStep.parse(values)
        except PayloadError as error:
            self._log("warning", f"ignoring a malformed sim step message: {error}")
            return
        if stamp_ns in self._done:  # the sim re-sent an observation we answered: our command was lost
            self.republished += 1
            self._outputs.command(stamp_ns, *self._done[stamp_ns])
            return
        if self._realtime and not sim_step.done and stamp_ns not in self._steps:  # once per step
            self._pending_events.append(stamp_ns)
        _remember(self._steps, stamp_ns, (sim_step.episode_id, sim_step.step), STAMP_MEMORY)
        self._flush()

    def episode_event(self, values: Mapping[str, str]) -> None:
        if values.get("event") != "start":
            return
        try:
            event = EpisodeEvent.parse(values)
        except PayloadError:
            self._log("warning", f"ignoring a malformed episode event: {dict(values)}")
            return
        _remember(self._seeds, event.episode_id, event.seed, EPISODE_MEMORY)
        self._flush()

    def action(self, stamp_ns: int, command: Command) -> None:
        if stamp_ns in self._done:  # the policy answered a re-sent observation again
            self.duplicates += 1
            self._outputs.command(stamp_ns, *self._done[stamp_ns])
            return
        if stamp_ns in self._pending:
            self.duplicates += 1
            return
        resolved = self._resolve(stamp_ns)
        if resolved is None:
            self._hold(stamp_ns, command)
            return
        self._answer(command, stamp_ns, *resolved)

    def trajectory(self, stamp_ns: int, plan: Plan) -> None:
        resolved = self._resolve(stamp_ns)
        if resolved is None:
            self._hold(stamp_ns, plan)
            return
        self._forward(plan, stamp_ns, *resolved)

    # -- bookkeeping ------------------------------------------------------------------------

    def _hold(self, stamp_ns: int, item: Command | Plan) -> None:
        _remember(self._pending, stamp_ns, item, PENDING_LIMIT)
        if len(self._pending) == PENDING_LIMIT and self._throttle.allows("pending"):
            self._log("warning", "actions are waiting for sim-step messages that never came (is sim_bridge_node running?)")

    def _resolve(self, stamp_ns: int) -> tuple[int, int, int] | None:
        where = self._steps.get(stamp_ns)
        if where is None or where[0] not in self._seeds:
            return None
        return where[0], where[1], self._seeds[where[0]]

    def _flush(self) -> None:
        for stamp in sorted(self._pending):
            resolved = self._resolve(stamp)
            if resolved is None:
                continue
            item = self._pending.pop(stamp)
            if isinstance(item, Plan):
                self._forward(item, stamp, *resolved)
            else:
                self._answer(item, stamp, *resolved)
        waiting = []
        for stamp in self._pending_events[-PENDING_LIMIT:]:
            resolved = self._resolve(stamp)
            if resolved is None:
                waiting.append(stamp)
                continue
            episode_id, step, seed = resolved
            self._event(episode_id, step, draw_event(self.spec, seed=seed, step=step), stamp)
        self._pending_events = waiting

    # -- outputs ----------------------------------------------------------------------------

    def _answer(self, command: Command, stamp_ns: int, episode_id: int, step: int, seed: int) -> None:
        action = command.positions
        if action.shape != (len(JOINT_NAMES),):
            # Not ours to judge: the sim refuses it, counts it and holds its last valid command.
            self._log("warning", f"forwarding a {action.shape[0]}-D action unchanged (expected 14)")
            noised, event = action, NoiseEvent(False, 0.0)
        else:
            noised, event = perturb(action, self.spec, seed=seed, step=step)
        names = list(command.names) if command.names else list(JOINT_NAMES)
        _remember(self._done, stamp_ns, (names, np.asarray(noised)), STAMP_MEMORY)
        self._outputs.command(stamp_ns, names, np.asarray(noised))
        self._event(episode_id, step, NoiseEvent(event.activated, float(event.beta)), stamp_ns)

    def _event(self, episode_id: int, step: int, event: NoiseEvent, stamp_ns: int) -> None:
        self._outputs.event(stamp_ns, NoiseEventMessage(
            episode_id=episode_id, step=step, preset=self.spec.name, p=float(self.spec.p), sigma=float(self.spec.sigma),
            activated=event.activated, beta=float(event.beta),
        ))

    def _forward(self, plan: Plan, stamp_ns: int, episode_id: int, step: int, seed: int) -> None:
        if not plan.points or any(point.shape != (len(JOINT_NAMES),) for point in plan.points):
            # Not ours to judge: the sim refuses it whole, logs why and counts it.
            self._log("warning", f"forwarding a malformed plan from step {step} unchanged")
            self._outputs.trajectory(stamp_ns, plan, None)
            return
        noised, _events = perturb_points(np.stack(plan.points), self.spec, seed=seed, first_step=step)  # (k, 14)
        self._outputs.trajectory(stamp_ns, plan, noised)
