"""A policy driving a robot through standard interfaces, ROS-free: the policy node's robot mode.

The robot shows joint states (its names, its units: :class:`acorn.robot.joint_map.JointMap`
converts) and a camera, and takes JointTrajectory messages. An operator starts a *run* (the
robot's equivalent of an episode) and stops it; the run also stops itself at its time limit.

- ``start(now_ns, seed)`` refuses (returning why) when there is no fresh joint state or frame, or
  the arms are not at the policy's start pose (the largest deviation is named); else the policy is
  reset (the scripted expert plans from ``seed``) and the run's clock starts at ``now_ns``.
- ``tick(now_ns)`` (the node's 50 Hz timer): stops the run at ``max_steps * DT``; checks that the
  newest joint state and frame are at most ``max_observation_age_s`` old on the robot clock (a
  stale stream stops the run, reason ``stale``); and when the plan sent runs low (``replan_steps`` after the last chunk's observation) it
  infers a chunk from the newest observation and sends it as one trajectory, stamped with that
  observation's stamp, point ``i`` at ``(i + 1) * DT``: action ``i`` is the target of the interval
  from the observation's step + i to the next, so it is due one period later (a
  joint_trajectory_controller point is where the joint should be at its time).

Every stop (the operator's, the time limit, a stale stream) sends a trajectory that holds the arms
where they are (one point at ``time_from_start`` 0: :func:`is_hold`). A run's start and end go out as
:class:`acorn.payloads.EpisodeEvent` values (``RUN_EVENTS``: the noise and monitor nodes follow runs
by them as they follow the sim's episodes): the start stamped with the run's start (its step 0),
the run's id (0, 1, ... per node) and the seed (the one asked for, else the run's id: the noise
draws of (seed, step) need one); the end stamped when it stopped, with its steps and reason. Success
is not known on a robot: the end says ``success`` false and the reason; the monitor records that
the outcome is unknown. Inference runs in ``tick`` here; how late a chunk is relative to its observation is the
trajectory's business (joint_trajectory_controller follows it from now on).
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from acorn.deploy.stage_log import Log
from acorn.payloads import EpisodeEvent
from acorn.robot.joint_map import JointMap, JointMapError
from acorn.sim.constants import DT_NS, START_ARM_POSE, joint_vector, step_of
from acorn.task import EPISODE_STEPS, JOINT_NAMES

#: How many chunks' leads the adapted replanning period goes by (the largest of them).
LEAD_MEMORY = 5
#: The adapted replanning period is at least this many inference times (inference at most a
#: quarter of the node's time).
INFERENCE_SHARE_LIMIT = 4
#: The policy's start pose (14,): gym-aloha's START_ARM_POSE, grippers as their normalised value.
START_POSE = joint_vector(START_ARM_POSE)
START_POSE.flags.writeable = False


class RunOutputs(Protocol):
    """Where a run's messages go (the node publishes them)."""

    def trajectory(self, stamp_ns: int, names: Sequence[str], times_ns: Sequence[int], points: np.ndarray) -> None:
        """A JointTrajectory for the robot's controller (robot joint names and units)."""

    def run_event(self, stamp_ns: int, event: EpisodeEvent) -> None:
        """A run started, or stopped: ``reason`` ``stopped`` (the operator), ``time_limit``, ``stale``."""


@dataclass(frozen=True)
class RobotRunConfig:
    """Attributes:
    max_steps: the run's time limit in control steps of DT.
    start_tolerance: largest |joint - start pose| accepted at start [rad; grippers normalised].
    max_observation_age_s: a joint state or frame older than this (robot clock) is stale [s].
    replan_steps: steps after a chunk's observation when the next chunk is inferred; -1: adapt to
        the measured latency (:meth:`RobotRun.replan_period`).
    execute_steps: with ``replan_steps`` -1, how many of a chunk's first points should be the ones
        executed (ACT's ``n_action_steps``).
    """

    max_steps: int = EPISODE_STEPS
    start_tolerance: float = 0.15
    max_observation_age_s: float = 0.2
    replan_steps: int = 25
    execute_steps: int = 25


@dataclass
class _Latest:
    stamp_ns: int = -1
    value: Any = None


class RobotRun:
    """See the module docstring."""

    def __init__(self, policy: Any, joint_map: JointMap, config: RobotRunConfig, outputs: RunOutputs, log: Log,
                 clock: Callable[[], int] | None = None) -> None:
        """``clock``: the robot clock's now [ns], read again after the policy's reset at a start (the
        scripted expert plans there for half a second, during which a node hears nothing)."""
        self.policy = policy
        self._clock = clock
        self.joint_map = joint_map
        self.config = config
        self._outputs = outputs
        self._log = log
        self._state = _Latest()  # (qpos (14,), qvel (14,)) in the policy's order and units
        self._image = _Latest()
        self.running = False
        self._start_ns = 0
        self._last_chunk_ns: int | None = None
        self.chunks = 0
        self.run_id = -1
        self.seed = -1
        self._leads: deque[int] = deque(maxlen=LEAD_MEMORY)
        self._inference_ns: deque[int] = deque(maxlen=LEAD_MEMORY)

    # -- the robot's streams ----------------------------------------------------------------
    def joint_state(self, stamp_ns: int, names: Sequence[str], positions: Sequence[float],
                    velocities: Sequence[float]) -> None:
        """A JointState; raises JointMapError when the robot lacks a policy joint."""
        qpos = self.joint_map.to_policy(names, positions)
        # ros2_control may leave velocity empty; the policies here do not read it
        qvel = self.joint_map.to_policy(names, velocities, velocity=True) if len(velocities) == len(names) else np.zeros(14)
        self._state = _Latest(stamp_ns, (qpos, qvel))

    def image(self, stamp_ns: int, frame: np.ndarray) -> None:
        self._image = _Latest(stamp_ns, frame)

    # -- the operator -----------------------------------------------------------------------
    def start(self, now_ns: int, seed: int | None = None) -> str | None:
        """Start a run; the reason it cannot start, or None."""
        if self.running:
            return "a run is going on; stop it first"
        stale = self._stale(now_ns)
        if stale:
            return stale
        qpos = self._state.value[0]
        deviation = np.abs(qpos - START_POSE)
        worst = int(np.argmax(deviation))
        if deviation[worst] > self.config.start_tolerance:
            return (f"not at the start pose: {JOINT_NAMES[worst]} is {qpos[worst]:.3f}, the start pose has "
                    f"{START_POSE[worst]:.3f} (tolerance {self.config.start_tolerance}); move the arms there first")
        if seed is not None and hasattr(self.policy, "task"):
            self.policy.reset(seed)  # the scripted expert plans from the seed
        else:
            self.policy.reset()
        ready_ns = self._clock() if self._clock is not None else now_ns
        self.running, self._start_ns, self._last_chunk_ns, self.chunks = True, ready_ns, None, 0
        self.run_id += 1
        self.seed = self.run_id if seed is None else int(seed)
        self._log("info", f"run {self.run_id} (seed {self.seed}) started at {ready_ns / 1e9:.3f} s")
        self._outputs.run_event(ready_ns, EpisodeEvent("start", self.run_id, self.seed))
        return None

    def stop(self, reason: str = "stopped", now_ns: int | None = None) -> None:
        """End the run: the arms are sent a trajectory holding them where they are (the last chunk
        would otherwise play on), and the outputs hear why."""
        if not self.running:
            return
        self.running = False
        end_ns = self._state.stamp_ns if now_ns is None else now_ns
        if self._state.value is not None:
            self._send(end_ns, self._state.value[0][None, :], first_ns=0)
        steps = 0 if now_ns is None else (now_ns - self._start_ns) // DT_NS
        self._log("info", f"run {self.run_id} ended ({reason}) after {steps} steps, {self.chunks} chunks, lead "
                          f"{self.lead_steps} steps, replanning every {self.replan_period()}")
        self._outputs.run_event(end_ns, EpisodeEvent("end", self.run_id, self.seed, steps=int(steps), reason=reason))

    # -- the clock --------------------------------------------------------------------------
    def tick(self, now_ns: int) -> None:
        if not self.running:
            return
        if now_ns - self._start_ns >= self.config.max_steps * DT_NS:
            self.stop("time_limit", now_ns)
            return
        stale = self._stale(now_ns)
        if stale:
            self._log("error", f"stopping the arms: {stale}")
            self.stop("stale", now_ns)  # holds them where they are
            return
        if self._state.stamp_ns < self._start_ns:
            return  # the first chunk answers an observation of the run (its stamp is a step of it)
        # Fixed: replan_steps after the chunk's observation on the node's clock. Adapted: once the
        # newest observation is that far past the chunk's (the lead already counts how late
        # observations come; measuring the period on the node's clock counted it twice, and at
        # 200 ms one way replanned every tick).
        newest = now_ns if self.config.replan_steps > 0 else self._state.stamp_ns
        due = self._last_chunk_ns is None or newest >= self._last_chunk_ns + self.replan_period() * DT_NS
        if due:
            self._infer(now_ns)

    def replan_period(self) -> int:
        """Steps from a chunk's observation to the next inference. Fixed (``replan_steps``), or
        adapted: a chunk inferred from the observation of step ``s`` reaches the robot ``lead``
        steps later (the observation's age when inference began, twice, as the plan's way back
        is taken to be as long as the observation's way in, plus the inference time; the largest
        of the last :data:`LEAD_MEMORY` chunks), and its points from ``s + lead`` on are executed
        until the next arrives; replanning every ``execute_steps - lead`` steps keeps the executed
        points the chunk's first ``execute_steps``, whatever the link's latency, down to a floor of
        INFERENCE_SHARE_LIMIT inference times (the largest of the last chunks)."""
        if self.config.replan_steps > 0:
            return self.config.replan_steps
        # Never more often than every INFERENCE_SHARE_LIMIT inference times: inference runs on the
        # node's executor, and replanning faster than the machine keeps up with queues the
        # observations, which then look older, which asks for faster replanning (measured, 200 ms
        # one way, compact ACT, this 2-core machine: a floor of 1 and of 2 inference times both
        # ran into joint states 0.75 s old within about a second).
        floor = max(1, math.ceil(INFERENCE_SHARE_LIMIT * max(self._inference_ns, default=0) / DT_NS))
        return max(floor, self.config.execute_steps - self.lead_steps)

    @property
    def lead_steps(self) -> int:
        """The measured lead (see :meth:`replan_period`) in steps; 0 before the first chunk."""
        return max(self._leads, default=0)

    def _stale(self, now_ns: int) -> str | None:
        """Why the streams are stale at ``now_ns``, or None. In a run, ages count from its start at
        the earliest (what queued while the policy was being reset arrives after the start)."""
        limit_ns = self.config.max_observation_age_s * 1e9
        since = self._start_ns if self.running else -1
        for what, latest in (("joint states", self._state), ("camera frames", self._image)):
            if latest.stamp_ns < 0:
                return f"no {what} received yet"
            if now_ns - max(latest.stamp_ns, since) > limit_ns:
                return f"{what} are stale: the newest is {(now_ns - latest.stamp_ns) / 1e6:.0f} ms old"
        return None

    def _infer(self, now_ns: int) -> None:
        from acorn.sim import Observation

        stamp_ns = self._state.stamp_ns
        began = time.perf_counter_ns()
        qpos, qvel = self._state.value
        step = max(0, step_of(stamp_ns, self._start_ns))
        observation = Observation(qpos=qpos, qvel=qvel, image=self._image.value, ee_positions=np.full((2, 3), np.nan),
                                  step=step, object_pose=np.zeros(7))
        chunk = np.asarray(self.policy.predict_action_chunk(observation), dtype=np.float64)  # (k, 14)
        inference_ns = time.perf_counter_ns() - began
        self._leads.append(int(math.ceil((2 * max(0, now_ns - stamp_ns) + inference_ns) / DT_NS)))
        self._inference_ns.append(inference_ns)
        self._last_chunk_ns = stamp_ns
        self.chunks += 1
        self._send(stamp_ns, chunk)

    def _send(self, stamp_ns: int, points: np.ndarray, first_ns: int = DT_NS) -> None:
        try:
            names, robot_points = self.joint_map.to_robot(points)
        except JointMapError as error:  # a chunk of the wrong width: the policy's fault, say so
            self._log("error", f"not sent: {error}")
            return
        times = [first_ns + i * DT_NS for i in range(len(robot_points))]
        self._outputs.trajectory(stamp_ns, names, times, robot_points)


def is_hold(times_ns: Sequence[int]) -> bool:
    """Whether a trajectory with these point times is a stop's hold (one point at 0): the noise node
    passes it on unperturbed, the monitor does not count it as the policy's."""
    return len(times_ns) == 1 and int(times_ns[0]) == 0
