"""safety_monitor_node: the paper's online safety terms, a live safety topic, /diagnostics, an
opt-in safety stop, and the MCAP recording of every episode.

A thin adapter around :class:`acorn.deploy.monitor_stage.MonitorStage` (its docstring is the
behaviour: a_t, AM-J/AM-E/TDL, thresholds, the safety stop, the recording). Every recorded topic
is subscribed with ``raw=True``; its CDR bytes go to the stage untouched and, for the topics the
stage computes from, are read for it by :mod:`acorn.cdr` (bytes it cannot read are warned about
and still recorded). Publishes the live safety topic SAFETY
(acorn_interfaces/msg/SafetyTerms: the step's terms as numbers, level OK/WARN/ERROR, the alerts;
its CDR built by :func:`acorn.bag.messages.safety_terms`, the bytes that are also recorded),
``/diagnostics`` every ``diagnostics_period`` s,
HALT (std_msgs/String), and RECORDER_STATUS (acorn_interfaces/msg/RecorderStatus: ``READY``
once every recorded topic has a publisher, which the launcher waits for; ``failed`` with the
episode and reason). On SIGINT/SIGTERM it drains what is queued, then finalises the open bag.
``interface:=robot``: runs on a robot's standard interfaces (:mod:`acorn_ros.monitor_robot_face`).
Parameters: :data:`acorn.deploy.monitor_config.PARAMETERS`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

from acorn_interfaces.msg import RecorderStatus as RecorderStatusMessage
from acorn_interfaces.msg import SafetyTerms
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_msgs.msg import String

from acorn import interfaces, topics
from acorn.bag.episodes import RECORDED_TOPICS
from acorn.bag.messages import payload_cdr, read_stamped_values, read_values, safety_terms
from acorn.cdr import JointStateValues, read_pose_positions
from acorn.deploy.monitor_config import CLOSE_CHECK_S, PARAMETERS, REALTIME_TOPICS, SUBSCRIBED_TOPICS, MonitorStageConfig
from acorn.deploy.monitor_stage import MonitorStage
from acorn.deploy.monitoring import Level
from acorn.deploy.recording import RECORDING_READY, describe_image_recording
from acorn.payloads import RECORDER_READY, RecorderStatus
from acorn_ros.messages import JOINTS, message_class, read_or_warn
from acorn_ros.monitor_robot_face import MonitorRobotFace
from acorn_ros.qos import DIAGNOSTICS_QOS, EVENT_SUBSCRIBER_QOS, RECORDER_IMAGE_QOS, RECORDER_STATUS_QOS, SAFETY_QOS, STATE_QOS
from acorn_ros.qos import offered_qos_yaml as _offered_qos_yaml
from acorn_ros.runtime import READY_MESSAGE, StackNode, declare_parameters, run_node, stage_log, use_node_scheduling

NODE_NAME = "safety_monitor_node"
__all__ = ["NODE_NAME", "PARAMETERS", "SafetyMonitorNode", "main"]
#: The message class of each recorded bag type.
#: The recorded topics not subscribed with STATE_QOS.
SUBSCRIPTION_QOS = {topics.CAMERA_IMAGE: RECORDER_IMAGE_QOS, topics.EPISODE_EVENTS: EVENT_SUBSCRIBER_QOS}
#: What rmw reports when it has no publication sequence number (rmw's UNSUPPORTED is UINT64_MAX).
_NO_SEQUENCE = (0, 2**64 - 1)


def _sequence_number(info: dict[str, Any]) -> int | None:
    number = info.get("publication_sequence_number")
    return None if number is None or number in _NO_SEQUENCE else int(number)


class SafetyMonitorNode(StackNode):
    """Messages in, :class:`MonitorStage` calls; its outputs out as messages."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME, namespace=topics.NAMESPACE)
        declare_parameters(self, PARAMETERS)
        def value(name: str) -> Any:
            return self.get_parameter(name).value

        use_node_scheduling(self, value("nice"), value("scheduler"))
        config = MonitorStageConfig.from_parameters(value)
        wire = {name: self.resolve_topic_name(topics.relative(name)) for name in RECORDED_TOPICS}
        self._canonical = {name: canonical for canonical, name in wire.items()}
        self._prefix = topics.diagnostics_name(self.get_namespace())
        self._safety_pub = self.create_publisher(SafetyTerms, topics.relative(topics.SAFETY), SAFETY_QOS)
        self._diagnostics_pub = self.create_publisher(DiagnosticArray, topics.relative(topics.DIAGNOSTICS), DIAGNOSTICS_QOS)
        self._halt_pub = self.create_publisher(String, topics.relative(topics.HALT), STATE_QOS)
        self._recorder_pub = self.create_publisher(RecorderStatusMessage, topics.relative(topics.RECORDER_STATUS), RECORDER_STATUS_QOS)
        self.create_timer(float(value("diagnostics_period")), self._on_diagnostics_timer)
        self._close_timer = self.create_timer(CLOSE_CHECK_S, self._on_close_timer, autostart=False)
        self._match_timer = None
        if value("interface") == "robot":
            self._robot = MonitorRobotFace(self, value, config, self._arm_close_timer)
            self._stage = self._robot.stage
            events = self.resolve_topic_name(topics.relative(topics.RUN_EVENTS))
            self._log_ready(config, f"{value('plan_topic')} (robot: runs from {events}, "
                                    f"joint states {value('robot_joint_state_topic')}, commands {value('controller_topic')})")
            return
        self._stage = MonitorStage(config, self, stage_log(self), wire=wire, qos_of=self._offered_qos)
        stage = self._stage
        now = time.monotonic
        # What the stage computes from, read from the recorded bytes (acorn.cdr).
        handlers: dict[str, Callable[[bytes], None]] = {
            topics.EPISODE_EVENTS: self._on_episode_event,
            topics.EE_POSES: lambda data: stage.ee_poses(*read_pose_positions(data), now()),
            topics.POLICY_STATUS: lambda data: stage.policy_status(read_values(interfaces.POLICY_STATUS, data)),
            topics.CHUNK_SWITCH: lambda data: stage.chunk_switch(read_values(interfaces.CHUNK_SWITCH, data)),
            config.action_topic: lambda data: self._on_action(JOINTS.decode(data)),
        }
        realtime = value("mode") == "realtime"
        # Episode events subscribed first. Nothing depends on the order the executor then serves
        # them in: the stage keeps a step that comes before its episode's start and computes one
        # that comes after its end (Episode.holds).
        self._unmatched: dict[str, Any] = {}  # recorded topic -> its subscription, until it has a publisher
        for name in sorted(SUBSCRIBED_TOPICS, key=lambda topic: topic != topics.EPISODE_EVENTS):
            if stage.recorder is None and name not in handlers:
                continue
            qos = SUBSCRIPTION_QOS.get(name, STATE_QOS)
            message_type = message_class(SUBSCRIBED_TOPICS[name])
            # rclpy passes the message info to a two-argument callback (its annotation says one).
            subscription = self.create_subscription(
                message_type, topics.relative(name), self._raw_callback(name, handlers.get(name)),
                qos, raw=True,
            )
            if stage.recorder is not None and (realtime or name not in REALTIME_TOPICS):
                self._unmatched[name] = subscription
        self._match_timer = self.create_timer(0.05, self._on_match_timer) if self._unmatched else None
        self._log_ready(config, wire[config.action_topic])

    def _log_ready(self, config: MonitorStageConfig, action_topic: str) -> None:
        terms = f"AM-J/AM-E/TDL from {config.references}" if self._stage.has_references else "AM-J/AM-E/TDL UNAVAILABLE (no references)"
        recording = config.recording
        where = f"recording to {recording.bag_dir} (images: {describe_image_recording(recording.images)})" if recording else "not recording"
        halt = config.halt
        halting = f"halt on: {halt.metric} > {halt.threshold:g} for {halt.steps} steps" if halt.enabled else "halt off"
        self.get_logger().info(f"{READY_MESSAGE}: a_t = {config.action_signal} ({action_topic}); {terms}; {where}; {halting}")

    def _raw_callback(self, name: str, handler: Callable[[bytes], None] | None) -> Callable[[bytes, dict[str, Any]], None]:
        def callback(data: bytes, info: dict[str, Any]) -> None:
            if handler is not None:  # unreadable: warned about, and still recorded as it was sent
                read_or_warn(self.get_logger(), handler, data, f"a message on {name}")
            self._stage.raw(name, data, _sequence_number(info), time.monotonic())

        return callback

    def _on_action(self, action: JointStateValues) -> None:
        self._stage.action(action.stamp_ns, action.position, time.monotonic())

    def _on_episode_event(self, data: bytes) -> None:
        stamp_ns, values = read_stamped_values(interfaces.EPISODE_EVENT, data)
        self._stage.episode_event(values, stamp_ns, time.monotonic())
        self._arm_close_timer()

    def _arm_close_timer(self) -> None:
        if self._stage.close_pending:
            self._close_timer.reset()

    def _on_close_timer(self) -> None:
        self._stage.close_due(time.monotonic())
        if not self._stage.close_pending:
            self._close_timer.cancel()

    def _on_match_timer(self) -> None:
        """RECORDER_STATUS ready once every recorded topic has a matched publisher (then stop)."""
        self._unmatched = {name: s for name, s in self._unmatched.items() if s.get_publisher_count() < 1}
        if not self._unmatched and self._match_timer is not None:
            self._match_timer.cancel()
            self._match_timer = None
            self.get_logger().info(f"{RECORDING_READY} ({len(SUBSCRIBED_TOPICS)} topics)")
            self.recorder_status(RecorderStatus(RECORDER_READY, topics=len(SUBSCRIBED_TOPICS)), self._stage.latest_stamp_ns)

    def offered_qos(self, topic: str) -> str:
        return self._offered_qos(topic)

    def _offered_qos(self, topic: str) -> str:
        """What the publishers of ``topic`` (a wire name) offer, as the bag records it (rosbag2's format)."""
        discovered = [info.qos_profile for info in self.get_publishers_info_by_topic(topic)]
        return _offered_qos_yaml(self._canonical.get(topic, topic), discovered)

    def _on_diagnostics_timer(self) -> None:
        statuses = []
        for entry in self._stage.diagnostics(time.monotonic()):
            status = DiagnosticStatus(level=bytes([int(entry.level)]), name=f"{self._prefix}: {entry.part}",
                                      message=entry.message, hardware_id=self._prefix)
            status.values = [KeyValue(key=key, value=text) for key, text in entry.values.items()]
            statuses.append(status)
        array = DiagnosticArray(status=statuses)
        array.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics_pub.publish(array)

    # -- the stage's outputs out (MonitorOutputs) -------------------------------------------

    def safety(self, stamp_ns: int, values: dict[str, object], level: Level, alerts: str) -> None:
        data = safety_terms(stamp_ns, values)
        self._safety_pub.publish(data)
        if self._stage.recording:
            self._stage.record(topics.SAFETY, data)  # what went out is what the bag holds

    def halt(self, reason: str) -> None:
        self._halt_pub.publish(String(data=reason))

    def recorder_status(self, status: RecorderStatus, stamp_ns: int) -> None:
        if self.context.ok():  # after SIGINT/SIGTERM only the log takes it
            self._recorder_pub.publish(payload_cdr(stamp_ns, interfaces.RECORDER_STATUS, status.values()))


    def close(self) -> None:
        """Finalise the open bag (SIGINT / SIGTERM / end of spin)."""
        self._stage.close_bag()


#: On SIGINT / SIGTERM, messages already delivered are still processed for this long [s] before
#: the bag is finalised (the launcher stops the stack right after the episode's end event, which
#: may still be queued here together with the last step's messages).
DRAIN_S = 0.5


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``safety_monitor_node``: SIGINT / SIGTERM first drain what is queued
    (``DRAIN_S``), then the bag is finalised, so nothing received is lost."""
    return run_node(SafetyMonitorNode, args, drain_s=DRAIN_S)


if __name__ == "__main__":
    raise SystemExit(main())
