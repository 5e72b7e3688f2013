"""A child of ``test_shm_repair.py``: ``pub`` or ``sub`` of reliable messages on one topic.

- ``sub``: prints ``matched`` once a publisher is there; then, ``BURSTS`` times, counts the
  messages of a burst until none came for ``QUIET_S`` after the last one and prints the count.
- ``pub``: prints ``matched`` once a subscription is there; for every line on stdin publishes
  ``COUNT`` messages back to back and prints ``sent``; it spins (its writer answers requests for
  samples again) until stdin closes.
"""

from __future__ import annotations

import sys
import threading
import time

from acorn.deploy.monitor_config import MonitorStageConfig

TOPIC = "/repair/chatter"
COUNT = 300
BURSTS = 3
QUIET_S = MonitorStageConfig.close_grace_s  # how long the monitor waits for an ended episode's last messages
LIMIT_S = 30.0


def main(role: str) -> None:
    import rclpy
    from std_msgs.msg import String

    from acorn_ros.qos import STATE_QOS
    from acorn_ros.runtime import StackNode

    rclpy.init()
    node = StackNode(f"repair_{role}")
    deadline = time.monotonic() + LIMIT_S
    if role == "sub":
        arrivals: list[float] = []
        subscription = node.create_subscription(String, TOPIC, lambda _m: arrivals.append(time.monotonic()), STATE_QOS)
        while subscription.get_publisher_count() < 1 and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        print("matched", flush=True)
        for burst in range(1, BURSTS + 1):
            before = len(arrivals)
            while time.monotonic() < deadline and len(arrivals) < burst * COUNT:
                if len(arrivals) > before and time.monotonic() - arrivals[-1] > QUIET_S:
                    break
                rclpy.spin_once(node, timeout_sec=0.02)
            print(len(arrivals) - before, flush=True)
    else:
        publisher = node.create_publisher(String, TOPIC, STATE_QOS)
        while publisher.get_subscription_count() < 1 and time.monotonic() < deadline:
            time.sleep(0.05)
        print("matched", flush=True)
        go = threading.Semaphore(0)
        done = threading.Event()

        def read_stdin() -> None:
            for _line in sys.stdin:
                go.release()
            done.set()

        threading.Thread(target=read_stdin, daemon=True).start()
        while not done.is_set() and time.monotonic() < deadline:
            if go.acquire(blocking=False):
                for index in range(COUNT):
                    publisher.publish(String(data=str(index)))
                print("sent", flush=True)
            rclpy.spin_once(node, timeout_sec=0.02)
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main(sys.argv[1])
