"""DDS transport of the stack: measuring the Fast DDS profile the launcher ships.

Why a profile: a 480x640 rgb8 frame is 921,600 bytes. Under Fast DDS defaults with
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, rmw_fastrtps uses UDP on 127.0.0.1 plus a shared-memory
transport whose segment (512 KiB) is smaller than one frame, so frames go as ~15 UDP fragments
into a receive buffer of the kernel default (208 KiB) and best-effort frames are lost whenever the
reader falls behind. :func:`measure_image_transport` measures loss and latency of the camera
topic (same QoS, same size, same rate) with and without a profile, in two processes, so the
choice is made on numbers (``acorn bench stack`` reports them).

``python -m acorn_ros.launcher.transport publish|subscribe ...`` are the two sides of the measurement.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from acorn.launcher.config import profile_env
from acorn.task import IMAGE_SIZE

MEASURE_TOPIC = "/acorn_transport_probe/image"


@dataclass(frozen=True)
class TransportResult:
    """Loss and one-way latency of ``sent`` frames of ``height x width`` rgb8 at ``rate_hz``."""

    label: str
    sent: int
    received: int
    latency_p50_ms: float
    latency_p99_ms: float

    @property
    def lost(self) -> int:
        return self.sent - self.received


def _node(domain_id: int, name: str) -> Any:  # rclpy types
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    return context, rclpy.create_node(name, context=context)


def _publish(domain_id: int, count: int, rate_hz: float, height: int, width: int, match_timeout: float) -> int:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import Image

    from acorn_ros.messages import image_message
    from acorn_ros.qos import IMAGE_QOS

    context, node = _node(domain_id, "transport_publisher")
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    publisher = node.create_publisher(Image, MEASURE_TOPIC, IMAGE_QOS)
    deadline = time.monotonic() + match_timeout
    while publisher.get_subscription_count() < 1:
        if time.monotonic() > deadline:
            print("no subscriber matched", file=sys.stderr)
            return 1
        executor.spin_once(timeout_sec=0.05)
    time.sleep(0.5)  # let the subscriber's side of the match settle too
    frame = np.random.default_rng(0).integers(0, 255, (height, width, 3), dtype=np.uint8)
    period = 1.0 / rate_hz
    next_time = time.monotonic()
    for _ in range(count):
        message = image_message(frame, time.time_ns())  # stamp = wall clock send time
        publisher.publish(message)
        next_time += period
        time.sleep(max(0.0, next_time - time.monotonic()))
    time.sleep(1.0)  # let the last frames arrive
    node.destroy_node()
    rclpy.try_shutdown(context=context)
    return 0


def _subscribe(domain_id: int, duration: float, out: Path) -> int:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import Image

    from acorn_ros.messages import ns_from_time
    from acorn_ros.qos import IMAGE_QOS

    context, node = _node(domain_id, "transport_subscriber")
    latencies: list[float] = []

    def on_image(message: Image) -> None:
        latencies.append((time.time_ns() - ns_from_time(message.header.stamp)) / 1e6)
        _ = np.frombuffer(message.data, dtype=np.uint8)  # touch the data as a policy would

    node.create_subscription(Image, MEASURE_TOPIC, on_image, IMAGE_QOS)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    deadline = time.monotonic() + duration
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    out.write_text(json.dumps(latencies))
    node.destroy_node()
    rclpy.try_shutdown(context=context)
    return 0


def measure_image_transport(
    label: str,
    *,
    profile: Path | None,
    domain_id: int,
    count: int = 250,
    rate_hz: float = 50.0,
    size: tuple[int, int] = IMAGE_SIZE,
    work_dir: Path,
    base_env: dict[str, str] | None = None,
) -> TransportResult:
    """Send ``count`` frames from one process to another and count what arrives, and how late."""
    env = profile_env(dict(os.environ if base_env is None else base_env), profile)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    out = work_dir / f"latencies-{label}.json"
    duration = 6.0 + count / rate_hz
    module = [sys.executable, "-m", "acorn_ros.launcher.transport"]
    subscriber = subprocess.Popen(
        module + ["subscribe", "--domain", str(domain_id), "--duration", str(duration), "--out", str(out)], env=env
    )
    try:
        publisher = subprocess.run(
            module
            + ["publish", "--domain", str(domain_id), "--count", str(count), "--rate", str(rate_hz)]
            + ["--size", str(size[0]), str(size[1])],
            env=env,
            timeout=duration + 30,
            check=False,
        )
        subscriber.wait(timeout=duration + 30)
    finally:
        if subscriber.poll() is None:
            subscriber.kill()
            subscriber.wait()
    if publisher.returncode != 0 or not out.exists():
        raise RuntimeError(f"transport measurement {label!r} failed (publisher exit {publisher.returncode})")
    latencies = np.asarray(json.loads(out.read_text()), dtype=np.float64)
    return TransportResult(
        label=label,
        sent=count,
        received=int(latencies.size),
        latency_p50_ms=float(np.percentile(latencies, 50)) if latencies.size else float("nan"),
        latency_p99_ms=float(np.percentile(latencies, 99)) if latencies.size else float("nan"),
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="one side of the image transport measurement")
    sub = parser.add_subparsers(dest="side", required=True)
    pub = sub.add_parser("publish")
    pub.add_argument("--domain", type=int, required=True)
    pub.add_argument("--count", type=int, default=250)
    pub.add_argument("--rate", type=float, default=50.0)
    pub.add_argument("--size", type=int, nargs=2, default=IMAGE_SIZE)
    pub.add_argument("--match-timeout", type=float, default=10.0)
    sub_ = sub.add_parser("subscribe")
    sub_.add_argument("--domain", type=int, required=True)
    sub_.add_argument("--duration", type=float, required=True)
    sub_.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    from acorn.environment import apply_defaults

    apply_defaults()
    if args.side == "publish":
        return _publish(args.domain, args.count, args.rate, args.size[0], args.size[1], args.match_timeout)
    return _subscribe(args.domain, args.duration, args.out)


if __name__ == "__main__":
    raise SystemExit(main())
