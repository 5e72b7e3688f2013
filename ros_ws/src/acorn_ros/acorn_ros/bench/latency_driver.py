"""The operator of :mod:`acorn_ros.bench.latency`'s runs, run inside the robot's namespace.

For each seed: the sim's reset (``/acorn/sim_bridge_node/reset``), a run started with that seed
(``/acorn/acorn_policy_node/start_run``, tried again while the arms settle at the start pose), the
run's end on RUN_EVENTS, then the sim's judgement (``~/task_outcome``). One JSON line per run on
stdout: the seed, the end's reason and steps, and the outcome (success, max_reward, starved_ticks:
the missed steps, ...).

    python -m acorn_ros.bench.latency_driver --episodes 20 --seed 1000 --timeout 60
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from typing import Any

from acorn import topics
from acorn.environment import apply_defaults


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, required=True)
    parser.add_argument("--seed", type=int, required=True)
    parser.add_argument("--timeout", type=float, default=60.0, help="longest wait for one run's end [s]")
    args = parser.parse_args(argv)
    apply_defaults()
    import rclpy
    from acorn_interfaces.msg import EpisodeEvent
    from acorn_interfaces.srv import Reset
    from std_srvs.srv import Trigger

    from acorn_ros.qos import EVENT_SUBSCRIBER_QOS

    rclpy.init()
    node = rclpy.create_node("latency_driver")
    ends: list[Any] = []

    def on_event(message: Any) -> None:
        if message.event == EpisodeEvent.END:
            ends.append(message)

    node.create_subscription(EpisodeEvent, topics.RUN_EVENTS, on_event, EVENT_SUBSCRIBER_QOS)
    clients = {name: node.create_client(kind, service) for name, kind, service in (
        ("reset", Reset, f"{topics.NAMESPACE}/sim_bridge_node/reset"),
        ("start", Reset, f"{topics.NAMESPACE}/acorn_policy_node/start_run"),
        ("outcome", Trigger, f"{topics.NAMESPACE}/sim_bridge_node/task_outcome"))}

    def call(name: str, request: Any) -> Any:
        client = clients[name]
        if not client.wait_for_service(timeout_sec=30.0):
            raise SystemExit(f"no {client.srv_name} service after 30 s")
        future = client.call_async(request)
        rclpy.spin_until_future_complete(node, future, timeout_sec=30.0)
        if future.result() is None:
            raise SystemExit(f"{client.srv_name} did not answer in 30 s")
        return future.result()

    def spin_for(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.02)

    try:
        for seed in range(args.seed, args.seed + args.episodes):
            if not call("reset", Reset.Request(seed=seed)).success:
                raise SystemExit(f"the sim refused reset {seed}")
            spin_for(0.5)
            refusals: list[str] = []
            for _attempt in range(50):
                started = call("start", Reset.Request(seed=seed))
                if started.success:
                    break
                refusals.append(started.message)
                spin_for(0.2)
            else:
                raise SystemExit(f"run {seed} did not start: first {refusals[0]!r}, last {refusals[-1]!r}")
            count = len(ends)
            deadline = time.monotonic() + args.timeout
            while len(ends) == count and time.monotonic() < deadline:
                rclpy.spin_once(node, timeout_sec=0.05)
            if len(ends) == count:
                raise SystemExit(f"run {seed} did not end within {args.timeout} s")
            end = ends[-1]
            outcome = json.loads(call("outcome", Trigger.Request()).message)
            print(json.dumps({**outcome, "seed": seed, "reason": end.reason, "steps": int(end.steps)}), flush=True)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
