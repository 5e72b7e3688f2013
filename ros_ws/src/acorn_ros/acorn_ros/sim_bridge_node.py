"""sim_bridge_node: the MuJoCo ALOHA transfer-cube sim (``acorn.sim``) on ROS 2 topics.

A thin adapter around :class:`acorn.deploy.sim_stage.SimStage` (its docstring is the protocol:
stamps, lockstep and real time, re-sends, refused commands). Publishes per control step, all with
the step's sim-time stamp: ``/clock``, SIM_STEP, EE_POSES, JOINT_STATES and, on the steps of
``image_period``, CAMERA_IMAGE; episode start/end on EPISODE_EVENTS (reliable, transient local: a
late joiner gets the last event); in real time the executed COMMAND and CHUNK_SWITCH. Takes
COMMAND (lockstep) or COMMAND_TRAJECTORY (real time) and HALT (std_msgs/String: hold the
position, end the episode as failed). The reset service (acorn_interfaces/srv/Reset) starts an
episode with the seed its request names and replies with the episode id and the seed used; a
request with ``seed = NEXT_SEED`` (-1, the default: a bare call) takes the ``seed`` parameter. Either
way the parameter becomes the seed used + 1, so N bare resets after ``seed = S`` use seeds
S..S+N-1 (``ros2 param set`` picks the next seed). In real time the node runs under
SCHED_FIFO ``realtime_priority`` (a robot controller's priority; it warns and runs normally where
that is not permitted), so its tick preempts the other nodes; under normal scheduling it may ask
for a longer CPU time slice (``time_slice_ms``) so that a tick's work is not cut short, and put its
middleware's threads under SCHED_IDLE (``background_scheduler``), leaving the tick's its own. With
``interface:=ros2_control`` it shows only a ros2_control robot's interfaces instead
(:mod:`acorn_ros.robot_face`). Parameters: :data:`acorn.deploy.sim_stage.PARAMETERS`.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from typing import Any

import numpy as np
from acorn_interfaces.msg import ChunkSwitch, EpisodeEvent
from acorn_interfaces.msg import SimStep as SimStepMessage
from acorn_interfaces.srv import Reset
from geometry_msgs.msg import PoseArray
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from acorn import interfaces, topics
from acorn.bag.messages import payload_cdr
from acorn.cdr import clock_cdr, flat_codec, pose_array_cdr
from acorn.deploy.scheduling import current_priority, use_idle_scheduling, use_realtime_priority, use_time_slice
from acorn.deploy.sim_stage import OBSERVATION_TOPICS, PARAMETERS, SimStage, SimStageConfig
from acorn.payloads import ChunkSwitchMessage, SimStep
from acorn.sim import JOINT_NAMES, AlohaSim, Observation, SimConfig
from acorn_ros import sim_camera
from acorn_ros.messages import (
    JOINTS,
    image_message,
    names_mismatch,
    ns_from_time,
    read_or_warn,
    trajectory_contents,
)
from acorn_ros.qos import CLOCK_QOS, EVENT_QOS, IMAGE_QOS, STATE_QOS
from acorn_ros.robot_face import RobotFace
from acorn_ros.runtime import READY_MESSAGE, StackNode, declare_parameters, run_node, stage_log

NODE_NAME = "sim_bridge_node"
__all__ = ["NODE_NAME", "PARAMETERS", "SimBridgeNode", "main"]


class SimBridgeNode(StackNode):
    """The sim behind topics: messages in, :class:`SimStage` calls; its outputs out as messages."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME, namespace=topics.NAMESPACE)
        declare_parameters(self, PARAMETERS)
        def value(name: str) -> Any:
            return self.get_parameter(name).value

        self._robot_face: RobotFace | None = None
        if value("interface") == "ros2_control":
            self._robot_face = RobotFace(self, value)
            self.get_logger().info(
                f"{READY_MESSAGE}: interface=ros2_control task={value('task')}: joint states on "
                f"{value('robot_joint_state_topic')}, camera on {value('robot_image_topic')}, trajectories from "
                f"{value('controller_topic')} at {value('control_rate')} Hz; waiting for {self.get_name()}/reset"
            )
            return
        mode: str = value("mode")
        self._frame_id: str = value("frame_id")
        self._camera_frame_id: str = value("camera_frame_id")
        sim = AlohaSim(
            SimConfig(
                task=value("task"), image_height=value("image_height"), image_width=value("image_width"), max_steps=value("max_steps"),
                end_on_success=value("end_on_success"), render_quality=value("render_quality"),
                render_images=value("publish_images"), image_period=value("image_period"),
            )
        )  # loads the MJCF (~0.1 s); the GL context is made on the first render
        wire = {name: self.resolve_topic_name(topics.relative(name)) for name in (*OBSERVATION_TOPICS, topics.CAMERA_IMAGE)}
        config = SimStageConfig(mode=mode, resend_period_s=value("resend_period"),
                                max_trajectory_points=value("max_trajectory_points"), render=value("render"),
                                background_scheduler=value("background_scheduler"))
        self._stage = SimStage(sim, config, self, stage_log(self), wire=wire, frame_deliverer=self._camera_process)

        self._step_codec = flat_codec(interfaces.SIM_STEP)
        self._clock_pub = self.create_publisher(Clock, topics.relative(topics.CLOCK), CLOCK_QOS)
        self._step_pub = self.create_publisher(SimStepMessage, topics.relative(topics.SIM_STEP), STATE_QOS)
        self._ee_pub = self.create_publisher(PoseArray, topics.relative(topics.EE_POSES), STATE_QOS)
        self._joint_pub = self.create_publisher(JointState, topics.relative(topics.JOINT_STATES), STATE_QOS)
        self._image_pub = self.create_publisher(Image, topics.relative(topics.CAMERA_IMAGE), IMAGE_QOS)
        self._event_pub = self.create_publisher(EpisodeEvent, topics.relative(topics.EPISODE_EVENTS), EVENT_QOS)
        if mode == "lockstep":
            self.create_subscription(JointState, topics.relative(topics.COMMAND), self._on_command, STATE_QOS, raw=True)
        else:
            self._executed_pub = self.create_publisher(JointState, topics.relative(topics.COMMAND), STATE_QOS)
            self._switch_pub = self.create_publisher(ChunkSwitch, topics.relative(topics.CHUNK_SWITCH), STATE_QOS)
            self.create_subscription(JointTrajectory, topics.relative(topics.COMMAND_TRAJECTORY), self._on_trajectory, STATE_QOS)
        self.create_subscription(String, topics.relative(topics.HALT), self._on_halt, STATE_QOS)
        self.create_service(Reset, topics.relative(topics.RESET_SERVICE), self._on_reset)
        self._current: list[tuple[object, object]] = []  # (publisher, message) of the current observation

        self.create_timer(value("resend_period") / 2.0, self._stage.resend_due)
        if mode == "realtime":
            self.create_timer(1.0 / value("control_rate"), self._stage.control_tick)
            if value("realtime_priority") > 0:
                refused = use_realtime_priority(value("realtime_priority"))
                if refused:
                    self.get_logger().warning(f"the control tick runs under normal scheduling: {refused}")
            if value("background_scheduler") == "idle" and not current_priority():
                # The tick runs on this thread (rclpy's executor); its middleware's threads can wait.
                refused = use_idle_scheduling(keep=threading.get_native_id())
                if refused:
                    self.get_logger().warning(f"the sim's middleware threads keep normal scheduling: {refused}")
            if value("time_slice_ms") > 0:  # the threads under normal scheduling (none under SCHED_FIFO)
                refused = use_time_slice(value("time_slice_ms"))
                if refused:
                    self.get_logger().warning(f"the control tick keeps the kernel's time slice: {refused}")
        self.get_logger().info(
            f"{READY_MESSAGE}: task={value('task')} mode={mode} image={value('image_height')}x{value('image_width')} "
            f"every {value('image_period')} step(s) "
            f"max_steps={value('max_steps')} next seed={value('seed')}; waiting for {topics.RESET_SERVICE}"
        )


    def _camera_process(self) -> tuple[str, dict[str, Any]]:
        """``render:=process``: the frame process's publisher (:mod:`acorn_ros.sim_camera`), on this
        node's camera topic, waiting for the subscribers this node's camera publisher has now."""
        return sim_camera.DELIVERER, {
            "topic": self._image_pub.topic_name, "frame_id": self._camera_frame_id,
            "node_name": f"{self.get_name()}_camera", "namespace": self.get_namespace(),
            "subscribers": self._image_pub.get_subscription_count(),
        }

    # -- messages in ------------------------------------------------------------------------

    def _on_reset(self, request: Reset.Request, response: Reset.Response) -> Reset.Response:
        seed = int(self.get_parameter("seed").value) if request.seed == Reset.Request.NEXT_SEED else int(request.seed)
        response.episode_id = -1
        response.seed = seed
        if seed < 0:
            response.success = False
            response.message = f"seed {request.seed} refused: give a seed >= 0, or {Reset.Request.NEXT_SEED} for the `seed` parameter"
            return response
        response.episode_id = self._stage.reset(seed)
        self.set_parameters([Parameter("seed", Parameter.Type.INTEGER, seed + 1)])
        response.success = True
        return response

    def _on_command(self, data: bytes) -> None:
        command = read_or_warn(self.get_logger(), JOINTS.decode, data, "a command")
        if command is not None:
            self._stage.command(command.stamp_ns, command.position, names_mismatch(command.names, JOINT_NAMES))

    def _on_trajectory(self, message: JointTrajectory) -> None:
        if self._stage.running:
            self._stage.trajectory(ns_from_time(message.header.stamp), *trajectory_contents(message))

    def _on_halt(self, message: String) -> None:
        self._stage.halt(message.data)

    # -- the stage's outputs out (SimOutputs) -----------------------------------------------

    def observation(self, stamp_ns: int, observation: Observation, step: SimStep) -> None:
        messages: list[tuple[object, object]] = [
            (self._clock_pub, clock_cdr(stamp_ns)),
            (self._step_pub, self._step_codec.encode(stamp_ns, step.values())),
            (self._ee_pub, pose_array_cdr(observation.ee_positions, stamp_ns, frame_id=self._frame_id)),
            (self._joint_pub, JOINTS.encode(stamp_ns, observation.qpos, velocities=observation.qvel)),
        ]
        if observation.image is not None:
            messages.append((self._image_pub, image_message(observation.image, stamp_ns, frame_id=self._camera_frame_id)))
        self._current = messages
        self.resend()

    def frame(self, stamp_ns: int, image: np.ndarray) -> None:
        self._image_pub.publish(image_message(image, stamp_ns, frame_id=self._camera_frame_id))

    def resend(self) -> None:
        for publisher, message in self._current:
            publisher.publish(message)  # type: ignore[attr-defined]

    def episode_event(self, stamp_ns: int, values: dict[str, object]) -> None:
        self._event_pub.publish(payload_cdr(stamp_ns, interfaces.EPISODE_EVENT, values))

    def executed(self, stamp_ns: int, command: np.ndarray) -> None:
        self._executed_pub.publish(JOINTS.encode(stamp_ns, command))

    def chunk_switch(self, stamp_ns: int, switch: ChunkSwitchMessage) -> None:
        self._switch_pub.publish(payload_cdr(stamp_ns, interfaces.CHUNK_SWITCH, switch.values()))

    def close(self) -> None:
        """Release the renderer's GL context before the process exits."""
        if self._robot_face is not None:
            self._robot_face.close()
        else:
            self._stage.close()


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``sim_bridge_node`` (``ros2 run acorn_ros sim_bridge_node``)."""
    return run_node(SimBridgeNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
