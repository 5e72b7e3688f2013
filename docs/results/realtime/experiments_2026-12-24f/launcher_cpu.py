"""The launcher's main thread's CPU time in one real-time episode, and how much of it its looks take.

usage: PYTHONPATH=WORKTREE/src:WORKTREE/ros_ws/src/acorn_ros python launcher_cpu.py OUT_DIR
(in the test environment, `eval "$(python -m acorn.environment)"`)

The stack in this process (the expert policy, 96x128, 200 steps, --unprivileged's settings), one
episode to warm up, then one measured: the main thread's CPU time (time.thread_time) over the
episode, and inside Stack._poll and Stack._spin (wrapped here, nothing else changed).
"""
import sys
import time
from pathlib import Path

from acorn.launcher.config import RunConfig
from acorn_ros.launcher.stack import Stack

out = Path(sys.argv[1])
config = RunConfig(policy="expert", noise="normal", episodes=2, seed=1000, mode="realtime", image_size=(96, 128),
                   bag_dir=out / "bags", cpu_threads=1, max_steps=200, realtime_priority=0, background_nice=19,
                   background_scheduler="idle", render="process", sessions="shared")
spent = {"poll": 0.0, "polls": 0, "spin": 0.0, "spins": 0}
poll, spin = Stack._poll, Stack._spin


def timed_poll(self: Stack) -> None:
    began = time.thread_time()
    poll(self)
    spent["poll"] += time.thread_time() - began
    spent["polls"] += 1


def timed_spin(self: Stack, seconds: float) -> None:
    began = time.thread_time()
    spin(self, seconds)
    spent["spin"] += time.thread_time() - began
    spent["spins"] += 1


Stack._poll, Stack._spin = timed_poll, timed_spin  # type: ignore[method-assign]
with Stack(config, log_dir=out / "logs") as stack:
    stack.run_episode(0)
    spent.update(poll=0.0, polls=0, spin=0.0, spins=0)
    wall, cpu = time.monotonic(), time.thread_time()
    outcome = stack.run_episode(1)
    wall, cpu = time.monotonic() - wall, time.thread_time() - cpu
print(f"{Stack.__module__} from {sys.modules[Stack.__module__].__file__}")
print(f"episode of {outcome.steps} steps, valid {outcome.valid}: {wall:.2f} s wall; the launcher's main thread "
      f"{cpu * 1e3:.0f} ms CPU, of it {spent['polls']} looks {spent['poll'] * 1e3:.0f} ms; "
      f"all its {spent['spins']} rclpy waits {spent['spin'] * 1e3:.0f} ms")
