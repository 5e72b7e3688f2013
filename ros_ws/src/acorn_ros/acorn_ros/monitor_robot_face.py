"""safety_monitor_node's robot mode (``interface:=robot``): the monitor on a robot's standard interfaces.

A thin adapter around :class:`acorn.robot.run_monitor.RunMonitor` (its docstring is the
behaviour) over a :class:`acorn.deploy.monitor_stage.MonitorStage` recording the robot's topics:
``robot_joint_state_topic`` (sensor_msgs/JointState), ``robot_image_topic`` (sensor_msgs/Image),
``plan_topic`` and ``controller_topic`` (trajectory_msgs/JointTrajectory; one topic when no noise
node sits between), the policy's RUN_EVENTS and the monitor's own SAFETY and HALT. Every one is
subscribed with ``raw=True``: its bytes are recorded untouched and read here for the core. No
``/acorn/sim/*`` topic is read.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from acorn import interfaces, topics
from acorn.bag.messages import read_stamped_values
from acorn.deploy.monitor_config import MonitorStageConfig
from acorn.deploy.monitor_stage import MonitorStage
from acorn.robot.joint_map import load_joint_map
from acorn.robot.run_monitor import TOPIC_KEYS, RunMonitor, recorded_topics, run_metadata
from acorn.robot.run_steps import RunSteps
from acorn.sim.kinematics import EndEffectors
from acorn_ros.messages import message_class, ns_from_time, trajectory_contents
from acorn_ros.qos import EVENT_SUBSCRIBER_QOS, RECORDER_IMAGE_QOS, STATE_QOS
from acorn_ros.runtime import stage_log

#: The stack's own topics among a run's (namespace-relative; the robot's are absolute).
_OURS = (topics.RUN_EVENTS, topics.SAFETY, topics.HALT)


class MonitorRobotFace:
    """The subscriptions of the robot mode on ``node`` (a SafetyMonitorNode: its outputs, timers
    and publishers are the stack mode's). ``event_done`` is called after each run event (the
    node arms its bag-close timer)."""

    def __init__(self, node: Any, value: Callable[[str], Any], config: MonitorStageConfig,
                 event_done: Callable[[], None]) -> None:
        self._node = node
        self._event_done = event_done
        robot_topics = {key: str(value(key)) for key in TOPIC_KEYS}
        joint_map = load_joint_map(value("joint_map"))
        settle_ns = int(float(value("settle")) * 1e9)
        recorded = recorded_topics(robot_topics)
        wire = {name: node.resolve_topic_name(topics.relative(name)) if name in _OURS else name for name in recorded}
        log = stage_log(node)
        self.stage = MonitorStage(config, node, log, wire=wire, qos_of=node.offered_qos, recorded=recorded,
                                  image_topic=robot_topics["robot_image_topic"],
                                  metadata=run_metadata(joint_map, robot_topics, settle_ns))
        self.monitor = RunMonitor(self.stage, RunSteps(joint_map, EndEffectors(config.task), settle_ns), log)
        self._states, self._plans, self._commands = (robot_topics[key] for key in
                                                      ("robot_joint_state_topic", "plan_topic", "controller_topic"))
        for name, msgtype in recorded.items():
            if name == topics.SAFETY:
                continue  # its own publication, recorded as it goes out
            if self.stage.recorder is None and name not in (self._states, self._plans, self._commands, topics.RUN_EVENTS):
                continue
            qos = {topics.RUN_EVENTS: EVENT_SUBSCRIBER_QOS, robot_topics["robot_image_topic"]: RECORDER_IMAGE_QOS}.get(
                name, STATE_QOS)
            node.create_subscription(message_class(msgtype), topics.relative(name) if name in _OURS else name,
                                     self._callback(name), qos, raw=True)

    def _callback(self, name: str) -> Callable[[bytes], None]:
        def callback(data: bytes) -> None:
            now = time.monotonic()
            try:
                self._read(name, data, now)
            except Exception as error:  # a message the core cannot read is warned about, still recorded
                self._node.get_logger().warning(f"ignoring a message on {name}: {error}", throttle_duration_sec=5.0)
            self.stage.raw(name, data, None, now)

        return callback

    def _read(self, name: str, data: bytes, now: float) -> None:
        if name == topics.RUN_EVENTS:
            stamp_ns, values = read_stamped_values(interfaces.EPISODE_EVENT, data)
            self.monitor.run_event(values, stamp_ns, now)
            self._event_done()
            return
        if name == self._states:
            message = deserialize_message(data, JointState)
            self.monitor.joint_state(ns_from_time(message.header.stamp), list(message.name),
                                     np.asarray(message.position, dtype=np.float64), now)
        if name in (self._plans, self._commands):
            message = deserialize_message(data, JointTrajectory)
            names, points, times = trajectory_contents(message)
            rows = np.array(points, dtype=np.float64).reshape(len(times), -1) if points else np.zeros((0, len(names)))
            stamp_ns = ns_from_time(message.header.stamp)
            if name == self._plans:
                self.monitor.plan(stamp_ns, names, times, rows)
            if name == self._commands:
                self.monitor.command(stamp_ns, names, times, rows)
