"""``acorn foxglove`` over ROS 2: subscribe to the stack's live topics and forward them to Foxglove.

The websocket side is :class:`acorn.deploy.live_view.LiveView`; the options are
:mod:`acorn_ros.commands.foxglove`'s.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from acorn import topics
from acorn.deploy.live_view import FORWARDED
from acorn_ros.qos import published_qos
from acorn_ros.tools.replay import message_class


def serve(args: argparse.Namespace) -> int:
    """Serve until Ctrl-C."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    from acorn.deploy.live_view import LiveView
    from acorn.deploy.recording import cdr_stamp_ns

    view = LiveView(host=args.host, port=args.port,
                    camera_period_s=1.0 / args.camera_rate if args.camera_rate > 0 else 0.0)
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node("acorn_foxglove", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)

    def forwarder(topic: str) -> Any:
        def on_message(cdr: bytes) -> None:
            view.forward(topic, cdr, cdr_stamp_ns(cdr) if topic == topics.CAMERA_IMAGE else 0)
        return on_message

    for topic, msgtype in FORWARDED.items():
        if topic == topics.CAMERA_IMAGE and args.camera_rate == 0:
            continue
        node.create_subscription(message_class(msgtype), topics.in_namespace(topic, args.namespace),
                                 forwarder(topic), published_qos(topic), raw=True)
    print(f"acorn foxglove: serving ws://{view.host}:{view.port} ({len(FORWARDED)} topics); "
          "Ctrl-C stops", flush=True)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        view.close()
        print("acorn foxglove: forwarded " + ", ".join(f"{t} {n}" for t, n in view.forwarded.items()), file=sys.stderr)
    return 0
