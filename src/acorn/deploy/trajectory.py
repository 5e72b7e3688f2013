"""Executing streamed trajectories at the control rate: the sim side of real time.

A trajectory is a plan for consecutive steps: point ``k`` of one stamped with the observation of
step ``a`` (its *anchor*) is the command for step ``a + k`` (``time_from_start = k * DT``). The
sim executes on its own clock: at step ``n`` it runs the point for ``n`` of the newest accepted
trajectory that covers ``n``, so a newer trajectory replaces an older one from its first step
on, and an older one keeps running while the next is late. A step that no trajectory covers is
*missed*: the last executed command is held and counted.

A trajectory is accepted or refused whole, with a reason and a counter (the last valid plan keeps
running):

- ``rejected_trajectories``: no points, more than ``max_points``, joint names unknown, missing or
  repeated, a point of the wrong length, NaN/Inf or outside the joint limits, ``time_from_start``
  not ``k * DT``, a stamp off the step grid or newer than the current observation;
- ``duplicate_trajectories``: the anchor of one already accepted;
- ``out_of_order_trajectories``: an anchor older than the newest accepted one;
- ``stale_trajectories``: stamped before the episode's start, or every point already in the past.

Every change of the trajectory that drives the executed step is a :class:`ChunkSwitch`.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from acorn.errors import ConfigError
from acorn.sim.commands import validate_command
from acorn.sim.constants import DT_NS, JOINT_NAMES

#: A plan's points: positions per point (lists, or the float64 arrays the ROS side converts to).
Points = Sequence[Sequence[float]] | Sequence[np.ndarray]

COUNTERS: tuple[str, ...] = (
    "missed_commands",
    "rejected_trajectories",
    "duplicate_trajectories",
    "out_of_order_trajectories",
    "stale_trajectories",
    "chunk_switches",
)


@dataclass(frozen=True)
class ChunkSwitch:
    """The executed plan changed at ``step`` to the trajectory anchored at ``anchor_step``.

    Attributes:
        step: the first step executed from the new trajectory.
        anchor_step: the step of the observation the new trajectory was computed from.
        jump: ``||new[step] - old[step]||_2`` with ``old`` the previous plan's point for
            ``step`` (the held command when the previous plan does not reach ``step``).
        age_steps: ``step - anchor_step``: how old that observation is, in control steps.
    """

    step: int
    anchor_step: int
    jump: float
    age_steps: int

    @property
    def age_ms(self) -> float:
        """The age of the new trajectory's observation on the sim clock [ms]."""
        return self.age_steps * DT_NS / 1e6


@dataclass(frozen=True)
class Tick:
    """What to execute at one step: ``command`` ``(14,)``, whether it was missed, any switch."""

    command: np.ndarray
    missed: bool
    switch: ChunkSwitch | None


class TrajectoryRefused(ValueError):
    """A trajectory refused whole; ``counter`` names the counter it was counted in."""

    def __init__(self, counter: str, reason: str) -> None:
        super().__init__(reason)
        self.counter = counter


class TrajectoryExecutor:
    """The trajectories of one episode and the command they give each step."""

    def __init__(self, *, max_points: int, joint_names: Sequence[str] = JOINT_NAMES, period_ns: int = DT_NS) -> None:
        if isinstance(max_points, bool) or not isinstance(max_points, int) or max_points < 1:
            raise ConfigError(f"max_points must be a positive integer, got {max_points!r}")
        self.max_points = max_points
        self.joint_names = tuple(joint_names)
        self.period_ns = period_ns
        self.counters = dict.fromkeys(COUNTERS, 0)
        self.switch_ages_steps: list[int] = []
        self._start_ns = 0
        self._held = np.zeros(len(self.joint_names))
        self._plans: OrderedDict[int, np.ndarray] = OrderedDict()  # anchor -> (k, 14), oldest first
        self._newest_anchor: int | None = None
        self._driving: int | None = None  # anchor of the trajectory that gave the last executed step

    def reset(self, *, start_ns: int, hold: np.ndarray) -> None:
        """Start an episode whose step 0 is stamped ``start_ns``, holding ``hold`` ``(14,)``."""
        self._start_ns = int(start_ns)
        self._held = np.asarray(hold, dtype=np.float64).copy()
        self._plans.clear()
        self._newest_anchor = None
        self._driving = None
        self.counters = dict.fromkeys(COUNTERS, 0)
        self.switch_ages_steps = []

    # -- receiving --------------------------------------------------------------------------

    def offer(
        self,
        stamp_ns: int,
        joint_names: Sequence[str],
        points: Points,
        times_from_start_ns: Sequence[int],
        *,
        current_step: int,
    ) -> int:
        """Accept a trajectory received while step ``current_step`` is the next to execute.

        Returns its anchor step.

        Raises:
            TrajectoryRefused: with the reason and the counter it was counted in; nothing else
                changes (the plan accepted before keeps running).
        """
        try:
            anchor, plan = self._checked(stamp_ns, joint_names, points, times_from_start_ns, current_step)
        except TrajectoryRefused as refusal:
            self.counters[refusal.counter] += 1
            raise
        self._plans[anchor] = plan
        self._newest_anchor = anchor
        return anchor

    def _checked(
        self,
        stamp_ns: int,
        joint_names: Sequence[str],
        points: Points,
        times_from_start_ns: Sequence[int],
        current_step: int,
    ) -> tuple[int, np.ndarray]:
        offset = int(stamp_ns) - self._start_ns
        if offset < 0:
            raise TrajectoryRefused("stale_trajectories", f"stamp {stamp_ns} ns is before the episode's start ({self._start_ns} ns)")
        anchor, remainder = divmod(offset, self.period_ns)
        if remainder:
            raise TrajectoryRefused(
                "rejected_trajectories",
                f"stamp {stamp_ns} ns is not the stamp of an observation (not a whole number of steps after the "
                f"episode's start {self._start_ns} ns); stamp a trajectory with the observation it was computed from",
            )
        if anchor > current_step:
            raise TrajectoryRefused(
                "rejected_trajectories", f"stamp of step {anchor} is newer than the current observation (step {current_step})"
            )
        if anchor in self._plans or anchor == self._newest_anchor:
            raise TrajectoryRefused("duplicate_trajectories", f"a trajectory from step {anchor} was accepted already")
        if self._newest_anchor is not None and anchor < self._newest_anchor:
            raise TrajectoryRefused(
                "out_of_order_trajectories",
                f"trajectory from step {anchor} arrived after the newer one from step {self._newest_anchor}",
            )
        plan = self._plan_array(joint_names, points, times_from_start_ns)
        if anchor + len(plan) <= current_step:
            raise TrajectoryRefused(
                "stale_trajectories",
                f"trajectory from step {anchor} ends at step {anchor + len(plan) - 1}, before the next step {current_step}",
            )
        return anchor, plan

    def _plan_array(
        self, joint_names: Sequence[str], points: Points, times_from_start_ns: Sequence[int]
    ) -> np.ndarray:
        def refuse(reason: str) -> TrajectoryRefused:
            return TrajectoryRefused("rejected_trajectories", reason)

        if len(points) == 0:
            raise refuse("trajectory has no points")
        if len(points) > self.max_points:
            raise refuse(f"trajectory has {len(points)} points, more than max_trajectory_points={self.max_points}")
        names = list(joint_names)
        unknown = [name for name in names if name not in self.joint_names]
        if unknown:
            raise refuse(f"unknown joint names {unknown}; expected {list(self.joint_names)}")
        missing = [name for name in self.joint_names if name not in names]
        if missing:
            raise refuse(f"missing joint names {missing}")
        if len(names) != len(self.joint_names):
            raise refuse(f"repeated joint names in {names}")
        order = [names.index(name) for name in self.joint_names]  # columns in our joint order
        if len(times_from_start_ns) != len(points):
            raise refuse(f"{len(times_from_start_ns)} times_from_start for {len(points)} points")
        rows = []
        for k, (point, time_ns) in enumerate(zip(points, times_from_start_ns, strict=True)):
            if int(time_ns) != k * self.period_ns:
                raise refuse(f"point {k} has time_from_start {time_ns} ns, expected {k * self.period_ns} ns (k * DT)")
            values = np.asarray(point, dtype=np.float64)
            if values.shape != (len(names),):
                raise refuse(f"point {k} has {values.size} positions for {len(names)} joint names")
            row = values[order]
            reason = validate_command(row)
            if reason is not None:
                raise refuse(f"point {k}: {reason}")
            rows.append(row)
        return np.stack(rows)  # (k, 14)

    # -- executing --------------------------------------------------------------------------

    def tick(self, step: int) -> Tick:
        """The command of ``step`` (steps come in increasing order)."""
        self._prune(step)
        covering = [anchor for anchor, plan in self._plans.items() if anchor <= step < anchor + len(plan)]
        if not covering:
            self.counters["missed_commands"] += 1
            return Tick(self._held.copy(), True, None)
        anchor = covering[-1]
        command = self._plans[anchor][step - anchor].copy()
        switch = None
        if anchor != self._driving:
            old = self._plans.get(self._driving) if self._driving is not None else None
            reference = (
                old[step - self._driving]  # type: ignore[operator]
                if old is not None and step - self._driving < len(old)  # type: ignore[operator]
                else self._held
            )
            switch = ChunkSwitch(step, anchor, float(np.linalg.norm(command - reference)), step - anchor)
            self.counters["chunk_switches"] += 1
            self.switch_ages_steps.append(switch.age_steps)
            self._driving = anchor
        self._held = command
        return Tick(command.copy(), False, switch)

    def _prune(self, step: int) -> None:
        # Only plans that end before ``step``; the driving one is kept while it covers, as the
        # reference of the next switch's jump.
        for anchor in [a for a, plan in self._plans.items() if a + len(plan) <= step]:
            del self._plans[anchor]

    def switch_age_summary(self) -> dict[str, float]:
        """``switch_age_p50_ms`` / ``switch_age_max_ms`` of this episode's switches (nan if none)."""
        if not self.switch_ages_steps:
            return {"switch_age_p50_ms": math.nan, "switch_age_max_ms": math.nan}
        ages_ms = np.asarray(self.switch_ages_steps) * self.period_ns / 1e6
        return {"switch_age_p50_ms": float(np.percentile(ages_ms, 50)), "switch_age_max_ms": float(ages_ms.max())}
