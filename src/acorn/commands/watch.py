"""``acorn watch``: a compact live view of the safety monitor (SAFETY and /diagnostics).

Prints one line per control step (status, AM-J / AM-E step terms and running means, the action
jump, the policy's latency and observation age, joints outside the band) and a line whenever a
/diagnostics status of the monitor changes level (e.g. to STALE when the inputs stop). On a
terminal without ``--once`` / ``--count`` the step line is refreshed in place and only alerts and
level changes scroll. Uses the ROS domain of the environment (ROS_DOMAIN_ID).
"""

from __future__ import annotations

import argparse
import sys
import time

from acorn import topics
from acorn.deploy.watch_view import format_diagnostic, format_safety
from acorn.errors import ConfigError


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("watch", help="live view of the safety monitor", description=__doc__)
    parser.add_argument("--once", action="store_true", help="print the first safety message and exit")
    parser.add_argument("--count", type=int, default=None, metavar="N", help="exit after N safety messages")
    parser.add_argument("--timeout", type=float, default=None, metavar="S",
                        help="give up (exit 1) if the messages have not come within S seconds")
    parser.add_argument("--namespace", default=topics.NAMESPACE,
                        help="the stack's ROS namespace (acorn run --namespace)")
    parser.add_argument("--topic", default=None,
                        help=f"live safety topic (default: the namespace's; {topics.SAFETY} in {topics.NAMESPACE})")
    parser.add_argument("--no-diagnostics", action="store_true", help="do not show /diagnostics changes")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    count = 1 if args.once else args.count
    if count is not None and count < 1:
        raise ConfigError(f"--count must be >= 1, got {count}")
    if args.timeout is not None and args.timeout <= 0:
        raise ConfigError(f"--timeout must be > 0 seconds, got {args.timeout}")
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    topic = args.topic or topics.in_namespace(topics.SAFETY, args.namespace)
    diagnostics_prefix = topics.diagnostics_name(args.namespace)
    live = count is None and sys.stdout.isatty()
    seen = 0
    levels: dict[str, int] = {}

    def on_safety(message: DiagnosticArray) -> None:
        nonlocal seen
        if not message.status:
            return
        values = {pair.key: pair.value for pair in message.status[0].values}
        text = format_safety(values)
        if live:
            line, _, alert = text.partition("\n")
            sys.stdout.write("\r\033[K" + line + ("\n" + alert + "\n" if alert else ""))
        else:
            sys.stdout.write(text + "\n")
        sys.stdout.flush()
        seen += 1

    def on_diagnostics(message: DiagnosticArray) -> None:
        for status in message.status:
            if not status.name.startswith(f"{diagnostics_prefix}:"):  # another stack's, or not ours
                continue
            level = int.from_bytes(status.level, "little") if isinstance(status.level, bytes) else int(status.level)
            if levels.get(status.name) != level:
                levels[status.name] = level
                prefix = "\r\033[K" if live else ""
                sys.stdout.write(prefix + format_diagnostic(level, status.name, status.message) + "\n")
                sys.stdout.flush()

    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node("acorn_watch", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    reliable = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(DiagnosticArray, topic, on_safety, reliable)
    if not args.no_diagnostics:
        node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics, 10)
    deadline = None if args.timeout is None else time.monotonic() + args.timeout
    try:
        while count is None or seen < count:
            if deadline is not None and time.monotonic() > deadline:
                print(f"acorn watch: {seen} of {count if count else 'any'} safety messages on {topic} "
                      f"within {args.timeout} s (is safety_monitor_node running in ROS_DOMAIN_ID "
                      "of this shell?)", file=sys.stderr)
                return 1
            executor.spin_once(timeout_sec=0.1)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    return 0
