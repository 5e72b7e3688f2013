"""A run's control steps from a robot's streams, ROS-free: what the monitor scores on a robot.

On a robot there is no sim step: the run's step ``k`` is the joint state stamped nearest
``start + k * DT`` (:meth:`acorn.deploy.episodes.Episode.step_of`; the first of two that round to
one step is kept, a step no joint state rounds to is missing). Per step:

- ``qpos``: the joint state, in the policy's order and units (:class:`acorn.robot.joint_map.JointMap`);
- ``ee_positions``: from ``qpos`` by the model's forward kinematics (:class:`acorn.sim.kinematics.EndEffectors`);
- ``policy_action``: the newest plan of the policy stamped at or before the step's observation,
  at the step's due time ``t_k + DT`` (its point ``i`` is due at ``(i + 1) * DT`` after its stamp;
  between points linear, after the last the last: joint_trajectory_controller's sampling);
- ``command``: the same from the trajectories sent to the controller (after the noise node; the
  policy's own plans when none sits between); NaN before the first.

A stop's hold (:func:`acorn.robot.policy_run.is_hold`) is neither. Steps before the run's first
plan are not the policy's and give no row. Online, a step is final once a joint state
``settle_ns`` newer has come (:meth:`RunSteps.settled`: a plan stamped before the step but arriving
later would change it); offline, every step is (:meth:`RunSteps.flush`). Both give the same
rows when every plan arrived within ``settle_ns`` of its stamp (:attr:`RunSteps.late_plans` counts
the others: the online terms used the plan before).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from acorn.robot.joint_map import JointMap
from acorn.robot.policy_run import is_hold
from acorn.sim.constants import DT_NS, step_of
from acorn.sim.kinematics import EndEffectors


@dataclass(frozen=True)
class RunStep:
    """One control step of a run (every vector in the policy's order and units)."""

    step: int
    stamp_ns: int
    qpos: np.ndarray  # (14,)
    ee_positions: np.ndarray  # (2, 3) [m]
    policy_action: np.ndarray  # (14,)
    command: np.ndarray  # (14,)


@dataclass
class _Plans:
    """Plans by stamp (times relative to it, points ``(k, 14)`` policy order)."""

    stamps: list[int] = field(default_factory=list)
    plans: dict[int, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)

    def add(self, stamp_ns: int, times_ns: Sequence[int], points: np.ndarray) -> None:
        if stamp_ns not in self.plans:
            self.stamps.append(stamp_ns)
            self.stamps.sort()
        self.plans[stamp_ns] = (np.asarray(times_ns, dtype=np.int64), points)

    def sample(self, stamp_ns: int) -> np.ndarray | None:
        """The newest plan stamped <= ``stamp_ns``, at ``stamp_ns + DT``; None before the first."""
        index = int(np.searchsorted(self.stamps, stamp_ns, side="right")) - 1
        if index < 0:
            return None
        start = self.stamps[index]
        times, points = self.plans[start]
        t = stamp_ns + DT_NS - start
        return np.array([np.interp(t, times, points[:, j]) for j in range(points.shape[1])], dtype=np.float64)


class RunSteps:
    """See the module docstring: ``start``, then the streams in any order, then ``settled`` / ``flush``."""

    def __init__(self, joint_map: JointMap, end_effectors: EndEffectors, settle_ns: int = 200_000_000) -> None:
        self.joint_map = joint_map
        self._ends = end_effectors
        self.settle_ns = int(settle_ns)
        self.start(0)

    def start(self, start_ns: int) -> None:
        """A new run whose step 0 is at ``start_ns``: everything of the previous one is dropped."""
        self.start_ns = int(start_ns)
        self._states: dict[int, tuple[int, np.ndarray]] = {}  # step -> (stamp, qpos)
        self._plans, self._commands = _Plans(), _Plans()
        self._done = -1  # the last step given out
        self._newest_ns = -1
        self.late_plans = 0

    def step_of(self, stamp_ns: int) -> int:
        return step_of(stamp_ns, self.start_ns)

    def joint_state(self, stamp_ns: int, names: Sequence[str], positions: Sequence[float] | np.ndarray) -> None:
        """A JointState (the robot's names and units); raises JointMapError for a robot that lacks a joint."""
        qpos = self.joint_map.to_policy(names, positions)
        self._newest_ns = max(self._newest_ns, stamp_ns)
        step = self.step_of(stamp_ns)
        if step >= 0 and step > self._done and step not in self._states:
            self._states[step] = (int(stamp_ns), qpos)

    def plan(self, stamp_ns: int, names: Sequence[str], times_ns: Sequence[int], points: np.ndarray) -> None:
        """The policy's plan (robot names and units)."""
        self._add(self._plans, stamp_ns, names, times_ns, points)

    def command(self, stamp_ns: int, names: Sequence[str], times_ns: Sequence[int], points: np.ndarray) -> None:
        """A trajectory sent to the controller (robot names and units)."""
        self._add(self._commands, stamp_ns, names, times_ns, points)

    def _add(self, plans: _Plans, stamp_ns: int, names: Sequence[str], times_ns: Sequence[int], points: np.ndarray) -> None:
        if is_hold(times_ns) or len(times_ns) == 0:
            return
        if self.step_of(stamp_ns) <= self._done:
            self.late_plans += 1
        rows = np.stack([self.joint_map.to_policy(names, row) for row in np.asarray(points, dtype=np.float64)])
        plans.add(int(stamp_ns), times_ns, rows)

    def settled(self) -> list[RunStep]:
        """The steps that are final now (a joint state ``settle_ns`` newer has come), in order."""
        return self._take(self._newest_ns - self.settle_ns)

    def flush(self, steps: int | None = None) -> list[RunStep]:
        """Every step not given out yet (the run ended; or a whole bag offline); with ``steps``
        (the end event's count) only the run's steps ``0 ... steps - 1``."""
        return self._take(None, steps)

    def _take(self, until_ns: int | None, steps: int | None = None) -> list[RunStep]:
        out = []
        for step in sorted(self._states):
            stamp_ns, qpos = self._states[step]
            if (until_ns is not None and stamp_ns > until_ns) or (steps is not None and step >= steps):
                break
            del self._states[step]
            self._done = step
            action, command = self._plans.sample(stamp_ns), self._commands.sample(stamp_ns)
            if action is None:
                continue  # before the policy's first plan
            out.append(RunStep(step, stamp_ns, qpos, self._ends.positions(qpos), action,
                               np.full(len(action), np.nan) if command is None else command))
        return out
