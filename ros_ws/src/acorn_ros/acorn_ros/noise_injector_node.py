"""noise_injector_node: the paper's Gaussian action noise between the policy and the sim.

Subscribes to POLICY_ACTION and publishes COMMAND (same stamp) plus one NOISE_EVENT per step
(episode id, step, preset, p, sigma, activated, beta) so bags show exactly what was injected.
The perturbation is ``acorn.noise.perturb(action, spec, seed=episode seed, step=k)``, where k
is the control step of the observation the action answers. k and the episode come from the
sim's SIM_STEP message with the action's stamp and the seed from the EPISODE_EVENTS start, so
the result depends only on (seed, k), never on timing: an action that arrives before the
sim-step or episode-start message it needs waits in a small buffer until they arrive.

Lockstep self-healing: a command published before the sim's subscription matched this node's
publisher (DDS discovery is not instantaneous) is lost for good on a volatile topic. So when the
sim re-sends an observation this node has already answered (a SIM_STEP with a known stamp), or
the policy answers one again, the cached command is published again; the noise event is not.

Real time (``mode: realtime``): the policy streams plans (POLICY_TRAJECTORY, stamped with the
observation of step a, point k for step a + k); each point is perturbed with the noise of its own
step, ``acorn.noise.perturb_points`` (= ``perturb`` of (seed, a + k)), and the plan goes on to
COMMAND_TRAJECTORY, which the sim executes at its own rate. A step's noise is thus the same in
both modes. POLICY_ACTION is not forwarded (the sim publishes the COMMAND it executed); the
NOISE_EVENT of step k goes out when its SIM_STEP arrives (the terminal step has none, as in
lockstep, where it gets no action).

Parameters: ``mode`` (lockstep or realtime), ``preset`` (none, light, normal, heavy or custom),
``p`` and ``sigma`` (only with ``preset: custom``; -1 means unset). Invalid values stop the node
at start-up with one line.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from acorn import topics
from acorn.deploy.modes import MODES
from acorn.errors import ConfigError
from acorn.noise import NOISE_PRESETS, NoiseEvent, NoiseSpec, draw_event, perturb, perturb_points
from acorn.payloads import NoiseEventMessage, PayloadError, SimStep
from acorn.sim import JOINT_NAMES
from acorn_ros.messages import (
    float_array,
    joint_positions,
    joint_state_message,
    key_values_message,
    ns_from_time,
    read_key_values,
    trajectory_contents,
)
from acorn_ros.qos import EVENT_SUBSCRIBER_QOS, STATE_QOS
from acorn_ros.runtime import READY_MESSAGE, ParameterSpec, declare_parameters, one_of, run_node

NODE_NAME = "noise_injector_node"
PRESETS = (*NOISE_PRESETS, NoiseSpec.CUSTOM)
UNSET = -1.0
#: How many stamps / episodes / waiting actions are remembered.
STAMP_MEMORY = 4096
EPISODE_MEMORY = 64
PENDING_LIMIT = 256


def _unset_or(low: float, high: float | None):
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


PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec(
        "mode", "lockstep", "lockstep (per-step actions to COMMAND) or realtime (plans to COMMAND_TRAJECTORY)",
        one_of(*MODES),
    ),
    ParameterSpec("preset", "none", f"noise level: {', '.join(PRESETS)}", one_of(*PRESETS)),
    ParameterSpec("p", UNSET, "custom: activation probability per step in [0, 1]", _unset_or(0.0, 1.0)),
    ParameterSpec("sigma", UNSET, "custom: std of beta (a = (1 + beta) a_gt), >= 0", _unset_or(0.0, None)),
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


class NoiseInjectorNode(Node):
    """POLICY_ACTION -> perturb -> COMMAND, with one NOISE_EVENT per step."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME, namespace=topics.NAMESPACE)
        declare_parameters(self, PARAMETERS)
        self.spec = noise_spec_from_parameters(
            self.get_parameter("preset").value, self.get_parameter("p").value, self.get_parameter("sigma").value
        )
        self._realtime = self.get_parameter("mode").value == "realtime"
        self._event_pub = self.create_publisher(DiagnosticArray, topics.relative(topics.NOISE_EVENT), STATE_QOS)
        if self._realtime:
            self._trajectory_pub = self.create_publisher(JointTrajectory, topics.relative(topics.COMMAND_TRAJECTORY), STATE_QOS)
            self.create_subscription(JointTrajectory, topics.relative(topics.POLICY_TRAJECTORY), self._on_trajectory, STATE_QOS)
        else:
            self._command_pub = self.create_publisher(JointState, topics.relative(topics.COMMAND), STATE_QOS)
            self.create_subscription(JointState, topics.relative(topics.POLICY_ACTION), self._on_action, STATE_QOS)
        self.create_subscription(DiagnosticArray, topics.relative(topics.SIM_STEP), self._on_sim_step, STATE_QOS)
        self.create_subscription(DiagnosticArray, topics.relative(topics.EPISODE_EVENTS), self._on_episode_event, EVENT_SUBSCRIBER_QOS)
        self._steps: OrderedDict[int, tuple[int, int]] = OrderedDict()  # stamp -> (episode, step)
        self._seeds: OrderedDict[int, int] = OrderedDict()  # episode -> seed
        self._pending: OrderedDict[int, JointState | JointTrajectory] = OrderedDict()  # stamp -> action or plan
        self._done: OrderedDict[int, JointState] = OrderedDict()  # stamp -> command published
        self._pending_events: list[int] = []  # realtime: stamps whose NOISE_EVENT waits for the seed
        self.duplicates = 0
        self.republished = 0
        self.get_logger().info(
            f"{READY_MESSAGE}: noise {self.spec.name} (p={self.spec.p}, sigma={self.spec.sigma}) "
            f"mode={self.get_parameter('mode').value}"
        )

    # -- bookkeeping ------------------------------------------------------------------------

    @staticmethod
    def _remember(table: OrderedDict, key: int, value: object, limit: int) -> None:
        table[key] = value
        table.move_to_end(key)
        while len(table) > limit:
            table.popitem(last=False)

    def _on_sim_step(self, message: DiagnosticArray) -> None:
        try:
            sim_step = SimStep.parse(read_key_values(message))
        except PayloadError as error:
            self.get_logger().warning(f"ignoring a malformed sim step message: {error}")
            return
        where = (sim_step.episode_id, sim_step.step)
        stamp = ns_from_time(message.header.stamp)
        if stamp in self._done:  # the sim re-sent an observation we answered: our command was lost
            self.republished += 1
            self._command_pub.publish(self._done[stamp])
            return
        if self._realtime and not sim_step.done and stamp not in self._steps:  # once per step
            self._pending_events.append(stamp)
        self._remember(self._steps, stamp, where, STAMP_MEMORY)
        self._flush()

    def _on_episode_event(self, message: DiagnosticArray) -> None:
        values = read_key_values(message)
        if values.get("event") != "start":
            return
        try:
            self._remember(self._seeds, int(values["episode_id"]), int(values["seed"]), EPISODE_MEMORY)
        except (KeyError, ValueError):
            self.get_logger().warning(f"ignoring a malformed episode event: {values}")
            return
        self._flush()

    def _resolve(self, stamp: int) -> tuple[int, int, int] | None:
        where = self._steps.get(stamp)
        if where is None or where[0] not in self._seeds:
            return None
        return where[0], where[1], self._seeds[where[0]]

    def _flush(self) -> None:
        for stamp in sorted(self._pending):
            resolved = self._resolve(stamp)
            if resolved is None:
                continue
            message = self._pending.pop(stamp)
            if isinstance(message, JointTrajectory):
                self._forward_trajectory(message, stamp, *resolved)
            else:
                self._answer(message, stamp, *resolved)
        waiting = []
        for stamp in self._pending_events[-PENDING_LIMIT:]:
            resolved = self._resolve(stamp)
            if resolved is None:
                waiting.append(stamp)
                continue
            episode_id, step, seed = resolved
            self._publish_event(episode_id, step, draw_event(self.spec, seed=seed, step=step), stamp)
        self._pending_events = waiting

    # -- actions ----------------------------------------------------------------------------

    def _on_action(self, message: JointState) -> None:
        stamp = ns_from_time(message.header.stamp)
        if stamp in self._done:  # the policy answered a re-sent observation again
            self.duplicates += 1
            self._command_pub.publish(self._done[stamp])
            return
        if stamp in self._pending:
            self.duplicates += 1
            return
        resolved = self._resolve(stamp)
        if resolved is None:
            self._remember(self._pending, stamp, message, PENDING_LIMIT)
            if len(self._pending) == PENDING_LIMIT:
                self.get_logger().warning(
                    "actions are waiting for sim-step messages that never came (is sim_bridge_node running?)",
                    throttle_duration_sec=5.0,
                )
            return
        self._answer(message, stamp, *resolved)

    def _answer(self, message: JointState, stamp: int, episode_id: int, step: int, seed: int) -> None:
        action = joint_positions(message)
        if action.shape != (len(JOINT_NAMES),):
            # Not ours to judge: the sim refuses it, counts it and holds its last valid command.
            self.get_logger().warning(f"forwarding a {action.shape[0]}-D action unchanged (expected 14)")
            noised, activated, beta = action, False, 0.0
        else:
            noised, event = perturb(action, self.spec, seed=seed, step=step)
            activated, beta = event.activated, event.beta
        names = list(message.name) if message.name else list(JOINT_NAMES)
        command = joint_state_message(names, np.asarray(noised), stamp)
        self._remember(self._done, stamp, command, STAMP_MEMORY)
        self._command_pub.publish(command)
        self._publish_event(episode_id, step, NoiseEvent(activated, float(beta)), stamp)

    def _publish_event(self, episode_id: int, step: int, event: NoiseEvent, stamp: int) -> None:
        values = NoiseEventMessage(
            episode_id=episode_id, step=step, preset=self.spec.name, p=float(self.spec.p), sigma=float(self.spec.sigma),
            activated=event.activated, beta=float(event.beta),
        ).values()
        self._event_pub.publish(key_values_message("noise", values, stamp))

    # -- plans (real time) ------------------------------------------------------------------

    def _on_trajectory(self, message: JointTrajectory) -> None:
        stamp = ns_from_time(message.header.stamp)
        resolved = self._resolve(stamp)
        if resolved is None:
            self._remember(self._pending, stamp, message, PENDING_LIMIT)
            return
        self._forward_trajectory(message, stamp, *resolved)

    def _forward_trajectory(self, message: JointTrajectory, stamp: int, episode_id: int, step: int, seed: int) -> None:
        names, points, _times = trajectory_contents(message)
        if not points or any(point.shape != (len(JOINT_NAMES),) for point in points):
            # Not ours to judge: the sim refuses it whole, logs why and counts it.
            self.get_logger().warning(f"forwarding a malformed plan from step {step} unchanged")
            self._trajectory_pub.publish(message)
            return
        noised, _events = perturb_points(np.stack(points), self.spec, seed=seed, first_step=step)  # (k, 14)
        for point, row in zip(message.points, noised, strict=True):  # names, stamp and times go on as received
            point.positions = float_array(row)
        self._trajectory_pub.publish(message)


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``noise_injector_node`` (``ros2 run acorn_ros noise_injector_node``)."""
    return run_node(NoiseInjectorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
