"""The child process of ``test_intra_process.py``: two StackNodes composed with intra-process
delivery, a talker and a listener, beside the test's probe in another process.

The talker waits until the middleware has matched one subscription (the probe's), publishes 20
messages and one more from another thread (while the executor waits with a 10 s timeout), then
spins one more second so that a copy of the middleware would have arrived too; it prints one JSON
line of what it saw.
"""

from __future__ import annotations

import json
import threading
import time

from acorn_ros import intra_process

TOPIC = "/intra/chatter"


def main() -> None:
    intra_process.enable()
    import rclpy
    from std_msgs.msg import String

    from acorn_ros.executor import LeanExecutor
    from acorn_ros.qos import STATE_QOS
    from acorn_ros.runtime import StackNode

    rclpy.init()
    talker, listener = StackNode("talker"), StackNode("listener")
    received: list[str] = []
    listener.create_subscription(String, TOPIC, lambda message: received.append(message.data), STATE_QOS)
    publisher = talker.create_publisher(String, TOPIC, STATE_QOS)
    executor = LeanExecutor()
    executor.add_node(talker)
    executor.add_node(listener)
    deadline = time.monotonic() + 20.0
    while publisher.get_subscription_count() < 1 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    matched = publisher.get_subscription_count()
    time.sleep(0.5)  # the probe's side of the match
    sent = [str(i) for i in range(20)]
    for text in sent:
        publisher.publish(String(data=text))
        executor.spin_once(timeout_sec=0.0)
    sent.append("from another thread")
    published: list[float] = []

    def publish_from_another_thread() -> None:
        published.append(time.monotonic())
        publisher.publish(String(data=sent[-1]))

    threading.Timer(0.2, publish_from_another_thread).start()
    while len(received) < len(sent) and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=10.0)  # the other thread's publication must wake this wait
    woken_after_s = time.monotonic() - published[0] if published else None
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.1)
    print(json.dumps({
        "sent": sent, "local": received, "matched": matched, "woken_after_s": woken_after_s,
        "graph_subscriptions": talker.count_subscribers(TOPIC),
    }), flush=True)
    executor.shutdown()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
