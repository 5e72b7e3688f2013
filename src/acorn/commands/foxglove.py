"""``acorn foxglove``: serve the running stack to Foxglove (websocket), for a live view.

Subscribes to the live topics of the ROS domain of this shell (ROS_DOMAIN_ID; ``acorn run
--domain-id N`` runs the stack in a known one) and forwards them through foxglove-sdk's
websocket server: the safety terms (also as numbers on /acorn/safety/values, for plot panels),
joint states, commands, policy actions, end-effector poses, /diagnostics and the camera at a
reduced rate. Open Foxglove, "Open connection", ws://HOST:PORT. Ctrl-C stops it.
"""

from __future__ import annotations

import argparse
import sys

from acorn import topics
from acorn.deploy.live_view import DEFAULT_PORT, FORWARDED
from acorn.errors import ConfigError


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("foxglove", help="serve the live topics to Foxglove (websocket)", description=__doc__)
    parser.add_argument("--host", default="127.0.0.1", help="address to listen on; 0.0.0.0 serves other machines too")
    parser.add_argument("--port", type=int, default=DEFAULT_PORT, help="TCP port (0: a free one, printed)")
    parser.add_argument("--camera-rate", type=float, default=5.0, metavar="HZ",
                        help="camera frames per second of sim time to forward (0: none)")
    parser.add_argument("--namespace", default=topics.NAMESPACE,
                        help="the stack's ROS namespace (acorn run --namespace); served under the stack's own names")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.camera_rate < 0:
        raise ConfigError(f"--camera-rate must be >= 0 Hz, got {args.camera_rate}")
    if not 0 <= args.port <= 65535:
        raise ConfigError(f"--port must be in 0..65535, got {args.port}")
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    from acorn.bag.messages import deserialize, values_of
    from acorn.bag.replay import message_class
    from acorn.deploy.live_view import LiveView
    from acorn.deploy.recording import cdr_stamp_ns
    from acorn_ros.qos import published_qos

    view = LiveView(host=args.host, port=args.port,
                    camera_period_s=1.0 / args.camera_rate if args.camera_rate > 0 else 0.0)
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node("acorn_foxglove", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)

    def forwarder(topic: str, msgtype: str):  # noqa: ANN202
        def on_message(cdr: bytes) -> None:
            view.forward(topic, cdr, cdr_stamp_ns(cdr) if topic == topics.CAMERA_IMAGE else 0)
            if topic == topics.SAFETY:
                view.publish_safety(values_of(deserialize(cdr, msgtype)))
        return on_message

    for topic, msgtype in FORWARDED.items():
        if topic == topics.CAMERA_IMAGE and args.camera_rate == 0:
            continue
        node.create_subscription(message_class(msgtype), topics.in_namespace(topic, args.namespace),
                                 forwarder(topic, msgtype), published_qos(topic), raw=True)
    print(f"acorn foxglove: serving ws://{view.host}:{view.port} ({len(FORWARDED)} topics + /acorn/safety/values); "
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
