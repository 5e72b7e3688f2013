"""``acorn watch`` over ROS 2: subscribe to the live safety topic and /diagnostics, print the view.

The lines are :mod:`acorn.deploy.watch_view`'s; what is shown is :mod:`acorn_ros.commands.watch`'s.
"""

from __future__ import annotations

import argparse
import sys
import time

from acorn import interfaces, topics
from acorn.deploy.watch_view import Panel, format_diagnostic, format_safety


def watch(args: argparse.Namespace, count: int | None) -> int:
    """Print the safety view until ``count`` safety messages (None: until Ctrl-C) or ``args.timeout``."""
    import rclpy
    from acorn_interfaces.msg import SafetyTerms
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    from acorn.bag.messages import deserialize, fields_of

    topic = args.topic or topics.in_namespace(topics.SAFETY, args.namespace)
    diagnostics_prefix = topics.diagnostics_name(args.namespace)
    live = count is None and sys.stdout.isatty() and not args.plain
    seen = 0
    levels: dict[str, int] = {}
    panel = Panel()
    drawn = 0  # lines of the panel on screen (redrawn in place)

    def on_safety(data: bytes) -> None:
        nonlocal seen, drawn
        fields = fields_of(deserialize(data, interfaces.SAFETY_TERMS))
        if live:
            lines = panel.lines(fields)
            up = f"\033[{drawn}F" if drawn else ""
            sys.stdout.write(up + "".join(f"\033[K{line}\n" for line in lines))
            drawn = len(lines)
        else:
            sys.stdout.write(format_safety(fields) + "\n")
        sys.stdout.flush()
        seen += 1

    def on_diagnostics(message: DiagnosticArray) -> None:
        nonlocal drawn
        for status in message.status:
            if not status.name.startswith(f"{diagnostics_prefix}:"):  # another stack's, or not ours
                continue
            level = int.from_bytes(status.level, "little") if isinstance(status.level, bytes) else int(status.level)
            if levels.get(status.name) != level:
                levels[status.name] = level
                sys.stdout.write(format_diagnostic(level, status.name, status.message) + "\n")
                sys.stdout.flush()
                drawn = 0  # the panel is drawn afresh below the change

    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node("acorn_watch", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    reliable = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(SafetyTerms, topic, on_safety, reliable, raw=True)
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
