"""Episode steps/s of the full ROS 2 stack vs the bare in-process loop; real-time step period; DDS.

Measured in one run, one after the other on this machine:

1. bare loop: ``acorn.policy.rollout.run_episode`` (sim, policy, noise) over the same seeds,
   policy and resolution, in this process, its sim rendering the same frames as the stack's
   (the launcher's ``image_period``: every ``n_action_steps``-th for a chunking ACT);
2. lockstep: the same episodes through the stack, interleaved with (1) seed by seed so that a
   change in machine load hits every loop alike (``acorn_ros.launcher.stack.Stack``: sim_bridge_node,
   acorn_policy_node, noise_injector_node and, unless ``--no-record``, safety_monitor_node), once
   with a process per node and once composed (sim, policy and noise in one process and executor,
   the monitor in its own); steps/s taken from the sim's own episode wall time (reset to end
   event), the ratio to (1) (target >= 0.9), the milliseconds per step above (1), and the CPU per
   step of the stack's processes and the launcher within the episodes;
3. real-time: one episode in ``realtime`` mode: p50/p99/max of the sim's wall-clock step period
   (target p99 <= 22 ms at 50 Hz) and the commands that missed their step;
4. DDS transport (``--transport``): loss and latency of the camera topic between two processes
   under Fast DDS defaults and under the profile the launcher ships.
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from acorn.task import EPISODE_STEPS, IMAGE_SIZE

#: Targets of issue 5's benchmark.
TARGET_RATIO = 0.9
TARGET_P99_MS = 22.0


@dataclass(frozen=True)
class LoopTiming:
    name: str
    episodes: int
    steps: int
    seconds: float
    successes: int

    @property
    def steps_per_second(self) -> float:
        return self.steps / self.seconds if self.seconds > 0 else 0.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--policy", default="expert", help="checkpoint folder or 'expert' (default expert)")
    parser.add_argument("--episodes", type=int, default=2, help="lockstep episodes per loop (default 2)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first episode (default 0)")
    parser.add_argument(
        "--image-size", type=int, nargs=2, default=IMAGE_SIZE, metavar=("H", "W"), help="camera frame size [px]"
    )
    parser.add_argument("--max-steps", type=int, default=EPISODE_STEPS, help="step limit per episode")
    parser.add_argument("--realtime-steps", type=int, default=250, help="steps of the real-time episode (0: skip)")
    parser.add_argument("--no-record", action="store_true", help="leave the safety monitor (bag recording) out")
    parser.add_argument("--transport", action="store_true", help="also measure DDS transport (defaults vs profile)")
    parser.add_argument("--transport-frames", type=int, default=250, help="frames per transport measurement")


class BareLoop:
    """The in-process loop (no ROS): sim rendering every ``image_period``-th frame + policy + noise none."""

    def __init__(self, policy_spec: str, size: tuple[int, int], max_steps: int, first_seed: int,
                 image_period: int = 1) -> None:
        from acorn.policy.checkpoint import load_policy
        from acorn.sim import AlohaSim, SimConfig

        self.sim = AlohaSim(
            SimConfig(image_height=size[0], image_width=size[1], max_steps=max_steps, image_period=image_period)
        )
        self.policy = load_policy(policy_spec)
        self.sim.reset(first_seed)
        self.sim.render()  # GL context made outside the timed loop (the node makes it at its first reset)

    def episode(self, seed: int) -> tuple[int, float, bool]:
        """(steps, seconds, success) of one episode from ``seed``."""
        from acorn.noise import NoiseSpec
        from acorn.policy.rollout import run_episode

        start = time.perf_counter()
        result = run_episode(self.sim, self.policy, NoiseSpec.parse("none"), seed)
        return result.num_steps, time.perf_counter() - start, bool(result.success)

    def close(self) -> None:
        self.sim.close()


def _stack_config(
    args: argparse.Namespace, *, mode: str, episodes: int, max_steps: int, bag_dir: Path, record: bool
) -> Any:  # a RunConfig, imported lazily
    from acorn.launcher.config import RunConfig

    return RunConfig(
        policy=args.policy,
        noise="none",
        episodes=episodes,
        seed=args.seed,
        mode=mode,  # type: ignore[arg-type]
        image_size=(args.image_size[0], args.image_size[1]),
        max_steps=max_steps,
        record=record,
        bag_dir=bag_dir,
    )


@dataclass
class StackTally:
    """One ROS loop's episodes so far: steps, the sim's episode seconds, successes, CPU seconds
    of its processes and of the launcher within the episodes."""

    name: str
    steps: int = 0
    seconds: float = 0.0
    successes: int = 0
    cpu_s: float = 0.0

    def timing(self, episodes: int) -> LoopTiming:
        return LoopTiming(self.name, episodes, self.steps, self.seconds, self.successes)

    @property
    def cpu_ms_per_step(self) -> float:
        return 1e3 * self.cpu_s / self.steps if self.steps else float("nan")


def time_lockstep(args: argparse.Namespace, work: Path) -> tuple[LoopTiming, list[StackTally], list[list[float]]]:
    """Bare and ROS episodes interleaved (bare seed s, each ROS loop seed s, next seed ...), so a
    change of machine load hits every loop alike: the stack of one process per node and the
    composed one (sim, policy and noise in one process, the monitor in its own). Returns the bare
    timing, each stack's tally and the per-seed ratios to the bare loop."""
    from contextlib import ExitStack

    from acorn.launcher.config import camera_image_period
    from acorn.launcher.outcome import StackError
    from acorn_ros.bench.profiling import cpu_seconds
    from acorn_ros.launcher.stack import Stack

    config = _stack_config(
        args, mode="lockstep", episodes=args.episodes, max_steps=args.max_steps, bag_dir=work / "bags",
        record=not args.no_record,
    )
    configs = {"separate": config, "composed": dataclasses.replace(config, composed=True, bag_dir=work / "bags-composed")}
    bare_loop = BareLoop(args.policy, config.image_size, args.max_steps, args.seed, camera_image_period(config))
    bare = [0, 0.0, 0]
    nodes = "4 nodes" if config.record else "3 nodes, no recording"
    tallies = {"separate": StackTally(f"ROS lockstep, stock: a process per node ({nodes})"),
               "composed": StackTally(f"ROS lockstep, composed fast path ({nodes})")}
    ratios: list[list[float]] = [[], []]
    compute, wait = [], []
    try:
        with ExitStack() as stacks:
            running = {name: stacks.enter_context(Stack(c, log_dir=work / f"lockstep-{name}")) for name, c in configs.items()}
            for index in range(args.episodes):
                steps, seconds, success = bare_loop.episode(args.seed + index)
                bare = [bare[0] + steps, bare[1] + seconds, bare[2] + success]
                for column, (name, stack) in enumerate(running.items()):
                    pids = [process.pid for process in stack.processes.values()]
                    cpu_before = sum(cpu_seconds(pid) for pid in pids) + time.process_time()
                    outcome = stack.run_episode(index)
                    cpu = sum(cpu_seconds(pid) for pid in pids) + time.process_time() - cpu_before
                    if not outcome.valid:
                        raise StackError(f"lockstep episode {index} ({name}) invalid: {outcome.reason} (logs in {work})")
                    tally = tallies[name]
                    tally.steps += outcome.steps
                    tally.seconds += outcome.wall_time_s
                    tally.successes += outcome.success
                    tally.cpu_s += cpu
                    ratios[column].append((outcome.steps / outcome.wall_time_s) / (steps / seconds))
                    if name == "separate":
                        compute.append(float(outcome.end_event.get("compute_p50_ms", "nan")))
                        wait.append(float(outcome.end_event.get("command_wait_p50_ms", "nan")))
    finally:
        bare_loop.close()
    print(
        f"ROS lockstep per step (median over steps, mean over episodes): sim step+render+publish "
        f"{sum(compute) / len(compute):.1f} ms, waiting for the policy -> noise -> command round trip "
        f"{sum(wait) / len(wait):.1f} ms"
    )
    return LoopTiming("bare in-process loop", args.episodes, *bare), list(tallies.values()), ratios  # type: ignore[arg-type]


def time_stack_realtime(args: argparse.Namespace, work: Path) -> dict[str, str]:
    from acorn.launcher.outcome import StackError
    from acorn_ros.launcher.stack import Stack

    # The control loop's own period: without the recorder competing for the CPU.
    config = _stack_config(
        args, mode="realtime", episodes=1, max_steps=args.realtime_steps, bag_dir=work / "bags", record=False
    )
    with Stack(config, log_dir=work / "realtime") as stack:
        outcome = stack.run_episode(0)
    if not outcome.valid:
        raise StackError(f"real-time episode invalid: {outcome.reason} (logs in {work / 'realtime'})")
    return outcome.end_event


def run(args: argparse.Namespace) -> int:
    seeds = [args.seed + i for i in range(args.episodes)]
    size = (args.image_size[0], args.image_size[1])
    work = Path(tempfile.mkdtemp(prefix="acorn-bench-stack-"))
    print(f"policy {args.policy}, {args.episodes} lockstep episodes (seeds {seeds[0]}..{seeds[-1]}), {size[0]}x{size[1]}, noise none")
    bare, tallies, ratios = time_lockstep(args, work)
    print(f"{'loop':<44} {'episodes':>8} {'steps':>6} {'seconds':>8} {'steps/s':>8} {'ms/step':>8} {'CPU ms/step':>11} {'success':>8}")
    bare_ms = 1e3 * bare.seconds / bare.steps
    print(f"{bare.name:<44} {bare.episodes:>8} {bare.steps:>6} {bare.seconds:>8.2f} {bare.steps_per_second:>8.1f} "
          f"{bare_ms:>8.2f} {'':>11} {bare.successes:>5}/{bare.episodes}")
    for tally in tallies:
        timing = tally.timing(bare.episodes)
        print(f"{timing.name:<44} {timing.episodes:>8} {timing.steps:>6} {timing.seconds:>8.2f} "
              f"{timing.steps_per_second:>8.1f} {1e3 * timing.seconds / timing.steps:>8.2f} {tally.cpu_ms_per_step:>11.1f} "
              f"{timing.successes:>5}/{timing.episodes}")
    for tally, per_seed_ratios in zip(tallies, ratios, strict=True):
        timing = tally.timing(bare.episodes)
        ratio = timing.steps_per_second / bare.steps_per_second if bare.steps_per_second else 0.0
        verdict = "meets" if ratio >= TARGET_RATIO else "below"
        overhead = 1e3 * timing.seconds / timing.steps - bare_ms
        per_seed = ", ".join(f"{r:.2f}" for r in per_seed_ratios)
        print(f"{tally.name}: ratio to bare {ratio:.2f} ({verdict} the target {TARGET_RATIO}), "
              f"{overhead:+.2f} ms per step above the bare loop; per seed, interleaved: {per_seed}")
        if timing.steps != bare.steps:
            print(f"warning: the loops ran different step counts ({timing.steps} vs {bare.steps})")

    if args.realtime_steps > 0:
        end = time_stack_realtime(args, work)
        p99 = float(end["period_p99_ms"])
        verdict = "meets" if p99 <= TARGET_P99_MS else "above"
        print(
            f"real-time ({args.realtime_steps} steps at 50 Hz, 3 nodes): step period p50 {float(end['period_p50_ms']):.1f} ms, "
            f"p99 {p99:.1f} ms ({verdict} the target {TARGET_P99_MS:.0f} ms), max {float(end['period_max_ms']):.1f} ms; "
            f"missed commands {end['missed_commands']}/{end['steps']}, stale {end['stale_commands']}, "
            f"rejected {end['rejected_commands']}"
        )

    if args.transport:
        from acorn.environment import FASTDDS_PROFILE
        from acorn_ros.launcher.domain import lease_domain
        from acorn_ros.launcher.transport import measure_image_transport

        print(f"DDS transport of {size[0]}x{size[1]} rgb8 frames, sensor-data QoS, 50 Hz, two processes:")
        for label, profile in (("Fast DDS defaults", None), ("shipped profile (SHM)", FASTDDS_PROFILE)):
            with lease_domain() as lease:
                result = measure_image_transport(
                    label.split()[0].lower(), profile=profile, domain_id=lease.domain_id,
                    count=args.transport_frames, size=size, work_dir=work,
                )
            print(
                f"  {label:<24} lost {result.lost}/{result.sent} ({100.0 * result.lost / result.sent:.1f} %), "
                f"latency p50 {result.latency_p50_ms:.2f} ms, p99 {result.latency_p99_ms:.2f} ms"
            )
    print(f"(node logs in {work})")
    return 0
