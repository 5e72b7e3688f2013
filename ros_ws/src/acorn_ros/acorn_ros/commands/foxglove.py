"""``acorn foxglove``: serve the running stack to Foxglove (websocket), for a live view.

Subscribes to the live topics of the ROS domain of this shell (ROS_DOMAIN_ID; ``acorn run
--domain-id N`` runs the stack in a known one) and forwards them through foxglove-sdk's
websocket server: the safety terms (acorn_interfaces/msg/SafetyTerms: a Plot panel offers each
term as a field), joint states, commands, policy actions, end-effector poses, /diagnostics and the camera at a
reduced rate. Open Foxglove, "Open connection", ws://HOST:PORT. Ctrl-C stops it.
"""

from __future__ import annotations

import argparse

from acorn import topics
from acorn.deploy.live_view import DEFAULT_PORT
from acorn.errors import ConfigError


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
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
    from acorn_ros.tools.foxglove import serve

    return int(serve(args))
