"""What the stack's per-step messages cost to write and read: rclpy message objects vs :mod:`acorn.cdr`.

``python -m acorn_ros.bench.messages [--repeat 5000]`` times, in one run and one process, for
each per-step message of the stack (the sim's JointState, SIM_STEP, PoseArray and Clock, the
policy's status): building the rclpy message and serialising it (what ``publish(message)`` does before
the middleware) against writing its CDR bytes, and deserialising it with rclpy (and reading the
values the core takes) against reading them from the bytes; prints microseconds and ratios.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable, Sequence

import numpy as np


def _microseconds(call: Callable[[], object], repeat: int) -> float:
    call()
    started = time.perf_counter()
    for _ in range(repeat):
        call()
    return (time.perf_counter() - started) / repeat * 1e6


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m acorn_ros.bench.messages", description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5000, help="calls timed per row (default 5000)")
    args = parser.parse_args(argv)
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseArray
    from rclpy.serialization import deserialize_message, serialize_message
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from acorn.cdr import clock_cdr, key_values_cdr, pose_array_cdr, read_key_values_cdr, read_pose_positions
    from acorn.payloads import PolicyStatus, SimStep
    from acorn.sim.constants import JOINT_NAMES
    from acorn_ros.messages import (
        JOINTS,
        joint_state_message,
        key_values_message,
        pose_array_message,
        pose_positions,
        read_key_values,
        time_from_ns,
    )

    rng = np.random.default_rng(0)
    qpos, qvel, ee = rng.normal(size=14), rng.normal(size=14), rng.normal(size=(2, 3))
    stamp = 123_456_789_012
    sim_step = SimStep(episode_id=3, step=17, reward=2, success=False, done=False, image=True).values()
    status = PolicyStatus(inference_latency_ms=21.25, observation_age_ms=0.0, queue_depth=3, stale_observations=0,
                          episode_id=1, step=9, extra={"refused_images": 0, "refused_joint_states": 0,
                                                       "waiting_steps": 0, "failed_inferences": 0}).values()
    joint_bytes = JOINTS.encode(stamp, qpos, velocities=qvel)
    step_bytes, status_bytes = key_values_cdr("sim_step", sim_step, stamp), key_values_cdr("policy", status, stamp)
    pose_bytes = pose_array_cdr(ee, stamp)

    def joint_values(message: JointState) -> object:
        return np.array(message.position), np.array(message.velocity), list(message.name)

    rows = [
        ("JointState, write", lambda: serialize_message(joint_state_message(JOINT_NAMES, qpos, stamp, velocities=qvel)),
         lambda: JOINTS.encode(stamp, qpos, velocities=qvel)),
        ("JointState, read", lambda: joint_values(deserialize_message(joint_bytes, JointState)), lambda: JOINTS.decode(joint_bytes)),
        ("SIM_STEP, write", lambda: serialize_message(key_values_message("sim_step", sim_step, stamp)),
         lambda: key_values_cdr("sim_step", sim_step, stamp)),
        ("SIM_STEP, read", lambda: read_key_values(deserialize_message(step_bytes, DiagnosticArray)),
         lambda: read_key_values_cdr(step_bytes)),
        ("policy status, write", lambda: serialize_message(key_values_message("policy", status, stamp)),
         lambda: key_values_cdr("policy", status, stamp)),
        ("policy status, read", lambda: read_key_values(deserialize_message(status_bytes, DiagnosticArray)),
         lambda: read_key_values_cdr(status_bytes)),
        ("PoseArray, write", lambda: serialize_message(pose_array_message(ee, stamp)), lambda: pose_array_cdr(ee, stamp)),
        ("PoseArray, read", lambda: pose_positions(deserialize_message(pose_bytes, PoseArray)), lambda: read_pose_positions(pose_bytes)),
        ("Clock, write", lambda: serialize_message(Clock(clock=time_from_ns(stamp))), lambda: clock_cdr(stamp)),
    ]
    print(f"{'message':<22} {'rclpy us':>9} {'acorn.cdr us':>13} {'ratio':>6}")
    for label, typed, direct in rows:
        a, b = _microseconds(typed, args.repeat), _microseconds(direct, args.repeat)
        print(f"{label:<22} {a:>9.1f} {b:>13.1f} {a / b:>5.1f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
