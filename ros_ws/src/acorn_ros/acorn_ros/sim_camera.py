"""The sim's camera as a process of its own: sim_bridge_node's ``render:=process`` deliverer.

:class:`acorn.sim.frame_process.FrameProcess` renders each frame in a child process;
:func:`image_publisher` is what that child delivers the frames with: a node of its own (named
after the sim's, ``<sim>_camera``, in the sim's namespace) publishing each frame as the
sensor_msgs/Image the sim would have published, on the sim's resolved camera topic, with its QoS,
stamp and frame id. A publisher of another process is discovered on its own: before the first
frame it waits (up to ``match_wait_s``) until it reaches as many subscribers as the sim's own
camera publisher had when it started the child, so that the frames of the first episode are not
published before the policy and the recorder listen.
"""

from __future__ import annotations

import time

import numpy as np
import rclpy
from rclpy.context import Context
from sensor_msgs.msg import Image

from acorn.sim.frame_process import Deliverer
from acorn_ros.messages import image_message
from acorn_ros.qos import IMAGE_QOS

#: ``FrameProcess``'s name for :func:`image_publisher`.
DELIVERER = "acorn_ros.sim_camera:image_publisher"


def image_publisher(
    topic: str, frame_id: str, node_name: str, namespace: str, subscribers: int, match_wait_s: float = 10.0,
) -> Deliverer:
    """Publish each ``(stamp_ns, frame)`` as an rgb8 Image on ``topic`` (absolute); see the module docstring."""
    context = Context()
    rclpy.init(args=[], context=context)
    node = rclpy.create_node(node_name, namespace=namespace, context=context)
    publisher = node.create_publisher(Image, topic, IMAGE_QOS)
    deadline = time.monotonic() + match_wait_s
    while publisher.get_subscription_count() < subscribers and time.monotonic() < deadline:
        time.sleep(0.01)
    if publisher.get_subscription_count() < subscribers:
        node.get_logger().warning(
            f"{publisher.get_subscription_count()} of the sim camera's {subscribers} subscribers discovered "
            f"after {match_wait_s:g} s; publishing on {topic} anyway")

    def deliver(stamp_ns: int, frame: np.ndarray) -> None:
        publisher.publish(image_message(frame, stamp_ns, frame_id=frame_id))

    def close() -> None:
        node.destroy_node()
        rclpy.shutdown(context=context)

    return deliver, close
