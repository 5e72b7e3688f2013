"""The sim as a ros2_control robot, ROS-free: what sim_bridge_node does in its robot face.

A robot shows only standard interfaces: joint states and a camera at its own rate, and a joint
trajectory controller that takes ``JointTrajectory`` messages. So here there are no step or
episode messages and no lockstep: each ``control_tick(now_ns)`` (50 Hz, free-running) commands
what the :class:`acorn.robot.follower.TrajectoryFollower` says for ``now_ns``, steps the physics
once, and hands out the new joint state (stamped ``now_ns``) and, on every ``image_period``-th
tick, the camera frame. ``reset(seed)`` (a service on the node, for tests and the operator)
starts the scene of ``seed`` again with the arm holding its start pose. The episode's step limit
and success do not stop a robot: after ``sim.config.max_steps`` ticks the physics holds (the
last state goes out again) until the next reset, and ``reward`` / ``success`` stay readable for a
test (a real robot has none). With a :class:`acorn.robot.joint_map.JointMap` the sim shows that
robot's joint names and gripper units, in joint states and in the trajectories it takes (the
shipped ``interbotix_aloha`` map makes it a simulated Interbotix ALOHA).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from acorn.deploy.stage_log import Log
from acorn.robot.follower import Points, TrajectoryFollower, TrajectoryRefused, check_joint_names
from acorn.robot.joint_map import JointMap, JointMapError, load_joint_map
from acorn.sim import AlohaSim, Observation
from acorn.task import JOINT_NAMES


class RobotOutputs(Protocol):
    """Where the robot face's results go (the node publishes them)."""

    def joint_state(self, stamp_ns: int, names: Sequence[str], position: np.ndarray, velocity: np.ndarray) -> None:
        """``sensor_msgs/JointState`` as joint_state_broadcaster publishes it."""

    def image(self, stamp_ns: int, frame: np.ndarray) -> None:
        """A camera frame ``(H, W, 3)`` uint8 RGB."""


@dataclass
class RobotCounters:
    """What the robot face counts (the node reports them on request)."""

    ticks: int = 0
    accepted_trajectories: int = 0
    refused_trajectories: int = 0
    held_ticks: int = 0  # ticks after the step limit: the physics held
    #: ticks at which the trajectory followed had run out (its last point held: the next one came
    #: too late): a robot's missed steps
    starved_ticks: int = 0
    max_reward: int = 0


class SimRobot:
    """See the module docstring. ``sim`` should not end on success (``SimConfig.end_on_success=False``)."""

    def __init__(self, sim: AlohaSim, outputs: RobotOutputs, log: Log, joint_map: JointMap | None = None) -> None:
        self.sim = sim
        self.joint_map = joint_map if joint_map is not None else load_joint_map("sim")
        self._outputs = outputs
        self._log = log
        self.counters = RobotCounters()
        self._observation: Observation | None = None
        self.follower: TrajectoryFollower | None = None
        self.reward = 0
        self.success = False
        self.seed: int | None = None
        self._reset_ns: int | None = None

    def reset(self, seed: int, now_ns: int | None = None) -> Observation:
        """Start the scene of ``seed``; the arms hold the start pose until a trajectory comes. With
        ``now_ns`` (the node's clock), a trajectory stamped before it is refused: it was planned
        for the scene before the reset (a stop's hold still on its way over a slow link would
        otherwise put the arms back where the last run left them)."""
        observation = self.sim.reset(seed)
        self._reset_ns = now_ns
        self._observation = observation
        self.follower = TrajectoryFollower(observation.qpos)
        self.reward, self.success, self.seed = 0, False, int(seed)
        self.counters = RobotCounters()
        self._log("info", f"robot reset to seed {seed}")
        return observation

    def trajectory(self, stamp_ns: int, names: Sequence[str], times_ns: Sequence[int],
                   points: Points, now_ns: int) -> str | None:
        """Offer a JointTrajectory to the controller; the reason it was refused, or None."""
        if self.follower is None:
            self.counters.refused_trajectories += 1
            reason = "the robot has not been reset yet (call the reset service first)"
            self._log("warning", f"trajectory refused: {reason}")
            return reason
        if stamp_ns and self._reset_ns is not None and stamp_ns < self._reset_ns:
            self.counters.refused_trajectories += 1
            reason = (f"stamped {(self._reset_ns - stamp_ns) / 1e6:.0f} ms before the scene's reset: planned for the "
                      "scene before it")
            self._log("warning", f"trajectory refused: {reason}")
            return reason
        try:
            self.follower.offer(stamp_ns, JOINT_NAMES, times_ns, self._policy_points(names, points), now_ns)
        except TrajectoryRefused as error:
            self.counters.refused_trajectories += 1
            self._log("warning", f"trajectory refused: {error}")
            return str(error)
        self.counters.accepted_trajectories += 1
        return None

    def _policy_points(self, names: Sequence[str], points: Points) -> list[np.ndarray]:
        """A trajectory's points in the robot's names and units -> the policy's order and units."""
        check_joint_names(names, self.joint_map.robot_names)
        converted = []
        for index, point in enumerate(points):
            try:
                converted.append(self.joint_map.to_policy(names, np.asarray(point, dtype=np.float64)))
            except (JointMapError, TypeError, ValueError) as error:
                raise TrajectoryRefused(f"point {index}: {error}") from None
        return converted

    def outcome(self) -> dict[str, object]:
        """The sim's judgement of the scene since its reset (a simulator's, for benchmarks and
        tests: a real robot has none): seed, success, max_reward and the counters."""
        return {"seed": self.seed, "success": self.success, **dataclasses.asdict(self.counters)}

    def control_tick(self, now_ns: int) -> None:
        """One 50 Hz tick: command, physics step, joint state (and frame) out, stamped ``now_ns``."""
        if self.follower is None or self._observation is None:
            return  # nothing to show before the first reset
        self.counters.ticks += 1
        if self.sim.done:
            self.counters.held_ticks += 1
            observation = self._observation
        else:
            command = self.follower.command(now_ns)
            self.counters.starved_ticks += self.follower.past_end(now_ns)
            result = self.sim.step(command)
            observation = result.observation
            self.reward, self.success = int(result.reward), self.success or bool(result.success)
            self.counters.max_reward = max(self.counters.max_reward, self.reward)
            self._observation = observation
        names, position = self.joint_map.to_robot(observation.qpos)
        _, velocity = self.joint_map.to_robot(observation.qvel, velocity=True)
        self._outputs.joint_state(now_ns, names, position, velocity)
        if observation.image is not None:  # held after the step limit, the camera still streams the scene, as a robot's does
            self._outputs.image(now_ns, observation.image)
