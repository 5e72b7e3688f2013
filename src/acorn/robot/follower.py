"""joint_trajectory_controller's semantics, ROS-free: what the sim does as a ros2_control robot.

A ``trajectory_msgs/JointTrajectory`` names its joints (any order) and gives points whose
``time_from_start`` is relative to ``header.stamp`` (a zero stamp: "now", when it arrives). As
ros2_control's joint_trajectory_controller does with position-only points:

- a new trajectory replaces the one being followed from its start time on (until then the old one
  keeps running);
- from its start to its first point the command moves linearly from where the commanded position
  was when it took over; between points, linearly; after the last point the last is held;
- a trajectory is refused whole, with the reason, and the one being followed goes on: no points,
  joint names that are not exactly the robot's (missing, unknown or repeated), a point of the wrong
  length, times not strictly increasing or negative, a position NaN/Inf or outside the joint
  limits (:func:`acorn.sim.commands.validate_command`, after reordering to the policy's order).

Times are integer nanoseconds on the robot's clock. ``command(now_ns)`` is the position to command
at ``now_ns`` in the policy's joint order and units (the sim's own).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from acorn.sim.commands import validate_command
from acorn.task import JOINT_NAMES

#: A trajectory's points: positions per point (lists, or the float64 arrays the ROS side converts to).
Points = Sequence[Sequence[float]] | Sequence[np.ndarray]


class TrajectoryRefused(ValueError):
    """A trajectory that cannot be followed; the message says why."""


def check_joint_names(names: Sequence[str], joints: Sequence[str]) -> None:
    """Refuse ``names`` unless they are exactly ``joints``, each once, in any order.

    Raises:
        TrajectoryRefused: naming the missing, unknown and repeated names.
    """
    names = [str(name) for name in names]
    missing = [name for name in joints if name not in names]
    unknown = sorted(set(names) - set(joints))
    repeated = sorted({name for name in names if names.count(name) > 1})
    if missing or unknown or repeated:
        parts = [f"missing {', '.join(missing)}" if missing else "", f"unknown {', '.join(unknown)}" if unknown else "",
                 f"repeated {', '.join(repeated)}" if repeated else ""]
        raise TrajectoryRefused("joint names must be the robot's joints, each once: " + "; ".join(p for p in parts if p))


@dataclass(frozen=True)
class _Plan:
    start_ns: int
    times_ns: np.ndarray  # (k,) strictly increasing, >= 0, relative to start_ns
    points: np.ndarray  # (k, 14) policy order


class TrajectoryFollower:
    """Follows the newest accepted trajectory (see the module docstring).

    ``hold`` ``(14,)`` is the command before any trajectory (the robot's start pose).
    """

    def __init__(self, hold: np.ndarray, joint_names: Sequence[str] = JOINT_NAMES) -> None:
        self.joint_names = tuple(joint_names)
        self.reset(hold)

    def reset(self, hold: np.ndarray) -> None:
        """Drop every trajectory and hold ``hold`` (an episode's reset)."""
        reason = validate_command(hold)
        if reason is not None:
            raise TrajectoryRefused(f"hold position refused: {reason}")
        self._held = np.array(hold, dtype=np.float64)
        self._current: _Plan | None = None
        self._from = self._held.copy()  # where the current plan started from
        self._pending: list[_Plan] = []  # accepted, start in the future, by start time
        self.accepted = 0
        self.refused = 0

    def offer(self, stamp_ns: int, names: Sequence[str], times_ns: Sequence[int], points: Points, now_ns: int) -> None:
        """Accept a trajectory (``stamp_ns`` 0: start at ``now_ns``), or raise TrajectoryRefused."""
        try:
            plan = self._checked(now_ns if stamp_ns == 0 else stamp_ns, names, times_ns, points)
        except TrajectoryRefused:
            self.refused += 1
            raise
        self.accepted += 1
        # A newer trajectory replaces every one that would start after it, and the current one from its start.
        self._pending = [p for p in self._pending if p.start_ns < plan.start_ns] + [plan]

    def _checked(self, start_ns: int, names: Sequence[str], times_ns: Sequence[int], points: Points) -> _Plan:
        names = [str(name) for name in names]
        check_joint_names(names, self.joint_names)
        if len(points) == 0:
            raise TrajectoryRefused("a trajectory needs at least one point")
        if len(times_ns) != len(points):
            raise TrajectoryRefused(f"{len(points)} points but {len(times_ns)} times")
        order = [names.index(name) for name in self.joint_names]
        rows = []
        for index, point in enumerate(points):
            values = np.asarray(point, dtype=np.float64)
            if values.shape != (len(names),):
                raise TrajectoryRefused(f"point {index} has {values.shape[0] if values.ndim == 1 else values.shape} "
                                        f"positions for {len(names)} joints")
            row = values[order]
            reason = validate_command(row)
            if reason is not None:
                raise TrajectoryRefused(f"point {index}: {reason}")
            rows.append(row)
        times = np.asarray(times_ns, dtype=np.int64)
        if times[0] < 0 or np.any(np.diff(times) <= 0):
            raise TrajectoryRefused(f"time_from_start must be >= 0 and strictly increasing, got {times.tolist()}")
        return _Plan(int(start_ns), times, np.stack(rows))

    def command(self, now_ns: int) -> np.ndarray:
        """``(14,)`` the position to command at ``now_ns``."""
        while self._pending and self._pending[0].start_ns <= now_ns:
            plan = self._pending.pop(0)
            self._from = self._sample(self._current, plan.start_ns)  # where the old plan was at the switch
            self._current = plan
        return self._sample(self._current, now_ns)

    def past_end(self, now_ns: int) -> bool:
        """Whether the trajectory followed at ``now_ns`` (as :meth:`command` last switched to it)
        has run out: a plan of several points whose last is due before ``now_ns``, so its last is
        held because nothing newer came in time (a stop's one-point hold is no such case)."""
        plan = self._current
        return plan is not None and len(plan.times_ns) > 1 and now_ns - plan.start_ns > int(plan.times_ns[-1])

    def _sample(self, plan: _Plan | None, now_ns: int) -> np.ndarray:
        if plan is None:
            return self._held.copy()
        t = now_ns - plan.start_ns
        times, points = plan.times_ns, plan.points
        if t < 0:
            return self._from.copy()  # before its start (a clock that went back): where it starts from
        if t >= times[-1]:
            return np.array(points[-1], dtype=np.float64)
        after = int(np.searchsorted(times, t, side="right"))  # first point later than t
        before_t, before = (0, self._from) if after == 0 else (int(times[after - 1]), points[after - 1])
        fraction = (t - before_t) / (int(times[after]) - before_t)
        return np.asarray(before + fraction * (points[after] - before), dtype=np.float64)
