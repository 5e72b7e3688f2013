"""Where the time of episodes through the full stack goes (lockstep or real time): cProfile inside every node.

``python -m acorn_ros.bench.profiling --image-size 480 640 --episodes 1 --out DIR`` (add
``--mode realtime`` for the real-time stack: CPU ms of each process per 20 ms tick) runs
the launcher's stack once without profiling (the honest steps/s) and once with every node under
``cProfile`` (a ``sitecustomize`` on the nodes' ``PYTHONPATH`` starts a profiler at interpreter
start and dumps it at exit, so no node code changes), then prints, per node, how its wall time
splits into waiting for DDS (``rcl_wait``) and the named costs below, and the top functions.

cProfile slows Python-heavy code (often 1.3-2x), so its numbers are shares, not rates; the rate
is the unprofiled run's. The unprofiled run also reads every node's CPU time (``/proc``) before
and after the episodes: CPU milliseconds per control step do not depend on how busy the machine
is, and bound the machine's steps/s (cores / CPU per step) whatever the parallelism.

Measured (2-core AMD EPYC shared with other jobs, load average 6-9; lockstep, NORMAL noise,
recording on unless said; CPU ms per step: sim / policy / noise / monitor / launcher = total):

=====================  ==================================  ========  ===================
run                    CPU ms per step                      one stack  bound on 2 idle cores
=====================  ==================================  ========  ===================
expert 480x640         19.7 / 6.4 / 2.4 / 8.8 / 1.3 = 38.6  17.9/s    52 steps/s
expert 480x640, no bag 19.4 / 6.3 / 2.4 / -   / 1.1 = 29.2  29.5/s    68 steps/s
expert 120x160         14.2 / 5.4 / 2.4 / 7.4 / 1.1 = 30.6  31.8/s    65 steps/s
compact ACT 480x640    22.2 / 13.1 / 2.5 / 9.9 / 1.5 = 49.2 15.3/s    41 steps/s
=====================  ==================================  ========  ===================

After rendering only the frames a chunking policy replans from (``RunConfig.image_period``) and
bounding each node's threads (``RunConfig.cpu_threads``), measured one after the other with one
of the two cores busy training (6000-step compact ACT, 3 episodes, ``--cpu-threads 1``):

=====================  ==================================  ========  ===================
run                    CPU ms per step                      one stack  bound on 2 idle cores
=====================  ==================================  ========  ===================
``--image-period 1``   19.2 / 6.0 / 2.5 / 9.0 / 1.4 = 38.1  32.9/s    53 steps/s
``--image-period 50``  3.0 / 3.9 / 1.8 / 3.6 / 1.2 = 13.4   105.4/s   149 steps/s
=====================  ==================================  ========  ===================

(the monitor's share falls too: with a frame every 50 steps it compresses 8 raw frames an
episode instead of 400). Torch's default of one thread per core, with two stacks side by side,
doubled the policy node's CPU per step (7.9 vs 4.0 ms) in the same conditions.

Where it goes (cProfile, expert 480x640): the sim node's render is ~85 % of its busy time
(``mjr_render`` ~15 ms + ``mjr_readPixels`` ~12 ms a frame on llvmpipe; ``mjr_render`` barely
shrinks at 120x160), physics < 1 ms a step; the expert's per-episode plan (~1.2 s) is most of
its node's CPU; the monitor spends its time in rclpy's executor (one wake-up per message of 13
recorded topics) and the recorder; DDS publish/take are a few percent everywhere.
"""

from __future__ import annotations

import argparse
import os
import pstats
import sys
import tempfile
import time
from pathlib import Path

from acorn.deploy.modes import MODES
from acorn.task import IMAGE_SIZE

#: Started in every node process when ACORN_PROFILE_DIR is set.
SITECUSTOMIZE = '''\
import atexit, cProfile, os, sys
_directory = os.environ.get("ACORN_PROFILE_DIR")
if _directory:
    _profile = cProfile.Profile()
    _profile.enable()

    def _acorn_dump_profile():
        _profile.disable()
        name = os.path.basename(sys.argv[0]) or "python"
        _profile.dump_stats(os.path.join(_directory, f"{name}-{os.getpid()}.prof"))

    atexit.register(_acorn_dump_profile)
'''

#: Named costs: label -> substrings of ``file:function`` whose *cumulative* time it is.
COSTS: dict[str, tuple[str, ...]] = {
    "start-up (imports)": ("<frozen importlib._bootstrap>:_find_and_load",),
    "wait for DDS (idle)": ("rclpy._rclpy_pybind11.wait>",),
    "render (mujoco.Renderer)": ("transfer_cube.py:render",),
    "physics (mj_step1/2)": ("mujoco._functions.mj_step1>", "mujoco._functions.mj_step2>"),
    "publish (serialise + DDS write)": ("rclpy._rclpy_pybind11.publish>",),
    "take (DDS read + deserialise)": ("take_message>",),
    "policy select_action": ("select_action",),
    "recording (EpisodeRecorder.record)": ("recording.py:record",),
    "bag chunk write (zstd + file)": ("writer.py:_flush_chunk",),
    "safety terms (OnlineSafetyMonitor.step)": ("monitor.py:step",),
}


def _key_text(key: tuple[str, int, str]) -> str:
    filename, _line, function = key
    if filename == "~":
        return function  # a builtin: "<built-in method rclpy._rclpy_pybind11.wait>"
    if filename.startswith("<"):
        return f"{filename}:{function}"
    return f"{Path(filename).name}:{function}"


def node_summary(path: Path, *, top: int = 12) -> str:
    """A node profile as text: wall time, the named costs, the top functions by own time."""
    stats = pstats.Stats(str(path))
    entries = stats.stats  # type: ignore[attr-defined]  # key -> (cc, nc, tottime, cumtime, callers)
    total = stats.total_tt  # type: ignore[attr-defined]
    lines = [f"{path.stem}: {total:.1f} s profiled"]
    for label, needles in COSTS.items():
        cumulative = 0.0
        for key, (_cc, _nc, _tt, cumtime, callers) in entries.items():
            text = _key_text(key)
            if any(needle in text for needle in needles):
                # Count only outermost calls: skip entries called by another matching entry.
                if not any(any(n in _key_text(c) for n in needles) for c in callers):
                    cumulative += cumtime
        if cumulative > 0.005 * total:
            lines.append(f"  {label:<42} {cumulative:7.2f} s  {100 * cumulative / total:5.1f} %")
    lines.append("  top own time:")
    ranked = sorted(entries.items(), key=lambda item: item[1][2], reverse=True)[:top]
    for key, (_cc, calls, tottime, _cum, _callers) in ranked:
        lines.append(f"    {tottime:7.2f} s {100 * tottime / total:5.1f} %  {calls:>8}  {_key_text(key)[:90]}")
    return "\n".join(lines)


def cpu_seconds(pid: int) -> float:
    """User + system CPU time [s] of process ``pid`` (all its threads), from /proc/<pid>/stat."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    ticks = int(fields[11]) + int(fields[12])  # utime, stime (fields 14 and 15 of proc(5))
    return ticks / os.sysconf("SC_CLK_TCK")


def run_stack(*, policy: str = "expert", episodes: int, image_size: tuple[int, int], record: bool,
              profile_dir: Path | None, log_dir: Path, bag_dir: Path, image_period: int | None = None,
              cpu_threads: int | None = None, mode: str = "lockstep",
              composed: bool = False) -> tuple[int, float, float, dict[str, float]]:
    """Bring a stack of ``policy`` up in ``mode`` and run ``episodes`` (noise NORMAL, seeds from 0).

    In real time the wall time is the sim's clock (50 Hz), so the rate says nothing; CPU ms per
    step (where each millisecond of a 20 ms tick goes, per process) and the sim's own tick
    numbers (printed from each end event) do.

    Returns (steps, episode wall [s], bring-up [s], CPU seconds per node spent inside the
    episodes; "launcher" is this process).
    """
    from acorn.environment import apply_defaults

    apply_defaults()
    from acorn.launcher.config import RunConfig
    from acorn_ros.launcher.stack import Stack

    env = dict(os.environ)
    if profile_dir is not None:
        site = Path(tempfile.mkdtemp(prefix="acorn-profile-site-"))
        (site / "sitecustomize.py").write_text(SITECUSTOMIZE)
        env["PYTHONPATH"] = os.pathsep.join([str(site), *filter(None, [env.get("PYTHONPATH", "")])])
        env["ACORN_PROFILE_DIR"] = str(profile_dir)
        profile_dir.mkdir(parents=True, exist_ok=True)
    config = RunConfig(policy=policy, noise="normal", episodes=episodes, seed=0, mode=mode,  # type: ignore[arg-type]
                       image_size=image_size, record=record, bag_dir=bag_dir, image_period=image_period,
                       cpu_threads=cpu_threads, composed=composed)
    started = time.monotonic()
    steps, wall = 0, 0.0
    with Stack(config, log_dir=log_dir, env=env) as stack:
        up = time.monotonic() - started
        pids = {name: process.pid for name, process in stack.processes.items()}
        before = {name: cpu_seconds(pid) for name, pid in pids.items()}
        before["launcher"] = time.process_time()
        for index in range(episodes):
            begin = time.monotonic()
            outcome = stack.run_episode(index)
            wall += time.monotonic() - begin
            steps += outcome.steps
            if mode == "realtime":
                end = outcome.end_event
                print(f"  episode {index}: tick p50/p99/max {end.get('period_p50_ms')}/{end.get('period_p99_ms')}/"
                      f"{end.get('period_max_ms')} ms, sim compute p50 {end.get('compute_p50_ms')} ms, missed "
                      f"{end.get('missed_commands')}/{end.get('steps')}, chunk age at switch p50 "
                      f"{end.get('switch_age_p50_ms')} ms")
        cpu = {name: cpu_seconds(pid) - before[name] for name, pid in pids.items()}
        cpu["launcher"] = time.process_time() - before["launcher"]
        time.sleep(1.5)  # let the monitor close the last bag before the nodes stop
    return steps, wall, up, cpu


def cpu_table(cpu: dict[str, float], steps: int) -> str:
    """CPU milliseconds per control step, per process and in total."""
    lines = [f"  {name:<22} {1000 * seconds / steps:6.1f} ms CPU / step" for name, seconds in cpu.items()]
    total = sum(cpu.values())
    lines.append(f"  {'total':<22} {1000 * total / steps:6.1f} ms CPU / step -> at most "
                 f"{steps / total * (os.cpu_count() or 1):.0f} steps/s on {os.cpu_count()} cores if nothing else ran")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", default="expert", help="checkpoint folder or 'expert' (default)")
    parser.add_argument("--image-size", type=int, nargs=2, default=IMAGE_SIZE, metavar=("H", "W"))
    parser.add_argument("--episodes", type=int, default=1)
    parser.add_argument("--no-record", action="store_true", help="without the monitor (no bag)")
    parser.add_argument("--skip-plain", action="store_true", help="only the profiled run")
    parser.add_argument("--no-profile", action="store_true", help="only the unprofiled run (rate, CPU per step)")
    parser.add_argument("--image-period", type=int, default=None,
                        help="camera frame every N steps (default: the launcher's choice, see RunConfig)")
    parser.add_argument("--cpu-threads", type=int, default=None, help="threads per node's numeric libraries")
    parser.add_argument("--mode", choices=MODES, default="lockstep",
                        help="realtime: CPU ms per 20 ms tick per process, the sim's tick period and missed steps")
    parser.add_argument("--composed", action="store_true",
                        help="lockstep: sim, policy and noise in one process (acorn run --composed)")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    tuning = {"image_period": args.image_period, "cpu_threads": args.cpu_threads, "mode": args.mode,
              "composed": args.composed}
    size = (args.image_size[0], args.image_size[1])
    out: Path = args.out
    record = not args.no_record
    if not args.skip_plain:
        steps, wall, up, cpu = run_stack(policy=args.policy, episodes=args.episodes, image_size=size, record=record,
                                         profile_dir=None, log_dir=out / "plain" / "logs",
                                         bag_dir=out / "plain" / "bags", **tuning)
        print(f"unprofiled: {steps} steps in {wall:.1f} s = {steps / wall:.1f} steps/s inside episodes "
              f"(images {size[0]}x{size[1]}, recording {'on' if record else 'off'}; bring-up {up:.1f} s)")
        print(cpu_table(cpu, steps))
    if args.no_profile:
        return 0
    steps, wall, up, _cpu = run_stack(policy=args.policy, episodes=args.episodes, image_size=size, record=record,
                                profile_dir=out / "profiles", log_dir=out / "profiled" / "logs",
                                bag_dir=out / "profiled" / "bags", **tuning)
    print(f"profiled:   {steps} steps in {wall:.1f} s = {steps / wall:.1f} steps/s (cProfile overhead included)")
    for path in sorted((out / "profiles").glob("*.prof")):
        print(node_summary(path))
    return 0


if __name__ == "__main__":
    sys.exit(main())
