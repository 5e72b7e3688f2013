"""The safety monitor's robot mode, ROS-free: runs instead of episodes, a robot's streams instead
of the sim's topics, the same :class:`acorn.deploy.monitor_stage.MonitorStage` behind them.

The monitor follows the policy node's RUN_EVENTS (a run's start and end, EpisodeEvent values) and
hears the robot's joint states, the policy's plans and the trajectories sent to the controller
(:class:`acorn.robot.run_steps.RunSteps` makes the run's steps of them). Each step goes to the
stage as the stack's steps do (its end-effector positions and its ``a_t``: the policy's action,
or with ``action_signal: command`` what the controller was sent), so the live safety topic,
/diagnostics, the thresholds, the safety stop and the bag per run are the stack's. A run's last
steps are given out at its end event, before the end itself.

A bag of a run holds the topics on the wire (:func:`recorded_topics`) and, in its metadata,
``interface: robot``, ``success_known: false`` (a robot reports no task success: scoring says SR
and the failure-conditioned terms are unknown), the joint map (JSON) and which topic is which, so
:func:`acorn.bag.robot_runs.read_robot_run` scores it without the node's parameters.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from typing import Final

import numpy as np

from acorn import interfaces, topics
from acorn.deploy.episodes import EpisodeTracker
from acorn.deploy.monitor_stage import MonitorStage
from acorn.deploy.stage_log import Log, Throttle
from acorn.robot.joint_map import JointMap, JointMapError
from acorn.robot.run_steps import RunStep, RunSteps

#: The ``interface`` metadata value of a robot run's bag.
ROBOT_INTERFACE: Final = "robot"
#: Metadata keys of a robot run's bag that name its topics.
TOPIC_KEYS: Final = ("robot_joint_state_topic", "robot_image_topic", "plan_topic", "controller_topic")


def recorded_topics(robot_topics: Mapping[str, str]) -> dict[str, str]:
    """What a run's bag holds (name -> type): the robot's joint states and camera, the policy's
    plans and the controller's trajectories (``robot_topics``: TOPIC_KEYS -> topic; plans and
    controller may be one topic), the run events, the live safety topic and the halt."""
    table = {
        robot_topics["robot_joint_state_topic"]: "sensor_msgs/msg/JointState",
        robot_topics["robot_image_topic"]: "sensor_msgs/msg/Image",
        robot_topics["plan_topic"]: "trajectory_msgs/msg/JointTrajectory",
        robot_topics["controller_topic"]: "trajectory_msgs/msg/JointTrajectory",
        topics.RUN_EVENTS: interfaces.EPISODE_EVENT,
        topics.SAFETY: interfaces.SAFETY_TERMS,
        topics.HALT: "std_msgs/msg/String",
    }
    return table


def run_metadata(joint_map: JointMap, robot_topics: Mapping[str, str], settle_ns: int) -> dict[str, str]:
    """The metadata a run's bag adds to the stack's (see the module docstring)."""
    return {"interface": ROBOT_INTERFACE, "success_known": "false", "joint_map": json.dumps(joint_map.to_dict()),
            "settle_ns": str(int(settle_ns)), **{key: robot_topics[key] for key in TOPIC_KEYS}}

_Add = Callable[[int, Sequence[str], Sequence[int], np.ndarray], None]


class RunMonitor:
    """See the module docstring."""

    def __init__(self, stage: MonitorStage, steps: RunSteps, log: Log) -> None:
        self.stage = stage
        self.steps = steps
        self._log = log
        self._throttle = Throttle(5.0)
        self._runs = EpisodeTracker()
        self._command = stage.config.action_signal == "command"

    def run_event(self, values: Mapping[str, str], stamp_ns: int, now_s: float) -> None:
        change = self._runs.follow(values, stamp_ns, self._log)
        if change == "started":
            self.steps.start(stamp_ns)
        elif change == "ended":
            self._give(self.steps.flush(_int(values.get("steps", ""))), now_s)
            if self.steps.late_plans:
                self._log("warning", f"run {values.get('episode_id')}: {self.steps.late_plans} plan(s) came more than "
                                     f"{self.steps.settle_ns / 1e6:.0f} ms after their stamp: the live terms of their "
                                     "steps used the plan before (the bag's scoring uses them)")
        self.stage.episode_event(values, stamp_ns, now_s)

    def joint_state(self, stamp_ns: int, names: Sequence[str], positions: Sequence[float] | np.ndarray, now_s: float) -> None:
        try:
            self.steps.joint_state(stamp_ns, names, positions)
        except JointMapError as error:
            self._warn("map", str(error))
            return
        if self._running:
            self._give(self.steps.settled(), now_s)

    def plan(self, stamp_ns: int, names: Sequence[str], times_ns: Sequence[int], points: np.ndarray) -> None:
        self._trajectory(self.steps.plan, stamp_ns, names, times_ns, points)

    def command(self, stamp_ns: int, names: Sequence[str], times_ns: Sequence[int], points: np.ndarray) -> None:
        self._trajectory(self.steps.command, stamp_ns, names, times_ns, points)

    @property
    def _running(self) -> bool:
        run = self._runs.episode
        return run is not None and run.active

    def _trajectory(self, add: _Add, stamp_ns: int, names: Sequence[str], times_ns: Sequence[int],
                    points: np.ndarray) -> None:
        try:
            add(stamp_ns, names, times_ns, points)
        except (JointMapError, ValueError) as error:
            self._warn("plan", f"a trajectory the joint map cannot read is not scored: {error}")

    def _give(self, steps: list[RunStep], now_s: float) -> None:
        for step in steps:
            self.stage.ee_poses(step.stamp_ns, step.ee_positions, now_s)
            self.stage.action(step.stamp_ns, step.command if self._command else step.policy_action, now_s)

    def _warn(self, kind: str, text: str) -> None:
        if self._throttle.allows(kind):
            self._log("warning", text)


def _int(text: str) -> int | None:
    try:
        return int(float(text))
    except ValueError:
        return None
