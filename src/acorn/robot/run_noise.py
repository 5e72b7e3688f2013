"""The noise node's robot mode, ROS-free: the paper's action noise on the way to a controller.

The policy's plans (JointTrajectory in the robot's names and units, stamped with the observation
they answer, point ``i`` due at ``(i + 1) * DT``: the action of step ``s + i``, ``s`` the stamp's
step in its run) are perturbed point by point with the noise of their own step,
:func:`acorn.noise.perturb_points` of (the run's seed, ``s + i``), the same draws as the stack's
lockstep and real-time modes, in the policy's units (grippers normalised), then converted back
and forwarded to the controller with names, stamp and times as received. Runs come from the policy
node's RUN_EVENTS (:class:`acorn.deploy.episodes.EpisodeTracker`, as the sim's episodes do).

Forwarded unperturbed: a stop's hold (:func:`acorn.robot.policy_run.is_hold`: the arms are
never perturbed while being stopped) and a plan no run covers (after its end). A plan that comes
before its run's start event (another topic, so another order) waits for it, at most
:data:`PENDING_LIMIT` plans; they go out when the start arrives. A plan the joint map cannot read
is forwarded unchanged with a warning: the controller refuses it whole, as a robot should.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from acorn.deploy.episodes import EpisodeTracker
from acorn.deploy.stage_log import Log, Throttle
from acorn.noise import NoiseSpec, perturb_points
from acorn.robot.joint_map import JointMap, JointMapError
from acorn.robot.policy_run import is_hold

PENDING_LIMIT = 16


@dataclass(frozen=True)
class RobotPlan:
    """A plan as received: its stamp, joint names, point times and positions ``(k, n)``, and
    the message it came in (what the node forwards with its positions replaced)."""

    stamp_ns: int
    names: Sequence[str]
    times_ns: Sequence[int]
    points: np.ndarray
    original: object = None


#: Sends a plan on: ``noised`` ``(k, n)`` in the plan's names and order, or None (unchanged).
Forward = Callable[[RobotPlan, np.ndarray | None], None]


class RunNoise:
    """See the module docstring."""

    def __init__(self, spec: NoiseSpec, joint_map: JointMap, forward: Forward, log: Log) -> None:
        self.spec = spec
        self.joint_map = joint_map
        self._forward = forward
        self._log = log
        self._throttle = Throttle(5.0)
        self._runs = EpisodeTracker()
        self._pending: list[RobotPlan] = []
        self.noised = 0
        self.unchanged = 0

    def run_event(self, values: Mapping[str, str], stamp_ns: int) -> None:
        self._runs.follow(values, stamp_ns, self._log)
        pending, self._pending = self._pending, []
        for plan in pending:
            self.plan(plan)

    def plan(self, plan: RobotPlan) -> None:
        run = self._runs.episode
        if is_hold(plan.times_ns):
            self._send(plan, None)
            return
        if run is None or plan.stamp_ns < run.start_ns:  # its start event has not come yet
            if len(self._pending) < PENDING_LIMIT:
                self._pending.append(plan)
                return
            self._warn("pending", f"forwarding a plan stamped {plan.stamp_ns / 1e9:.3f} s unperturbed: no run start covers it")
            self._send(plan, None)
            return
        if not run.covers(plan.stamp_ns):
            self._send(plan, None)  # after the run's end
            return
        try:
            order = self.joint_map.indices(plan.names)  # policy joint i is the plan's column order[i]
            policy_points = np.stack([self.joint_map.to_policy(plan.names, row) for row in plan.points])
        except (JointMapError, ValueError) as error:
            self._warn("map", f"forwarding an unreadable plan unperturbed: {error}")
            self._send(plan, None)
            return
        noised, _events = perturb_points(policy_points, self.spec, seed=run.seed, first_step=run.step_of(plan.stamp_ns))
        _names, robot = self.joint_map.to_robot(noised)
        out = np.array(plan.points, dtype=np.float64)
        out[:, order] = robot
        self.noised += 1
        self._send(plan, out)

    def _send(self, plan: RobotPlan, noised: np.ndarray | None) -> None:
        if noised is None:
            self.unchanged += 1
        self._forward(plan, noised)

    def _warn(self, kind: str, text: str) -> None:
        if self._throttle.allows(kind):
            self._log("warning", text)
