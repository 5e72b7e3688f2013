"""Real time next to lockstep on the same seeds and noise draws: missed steps, tick period, chunk age.

``acorn bench realtime --policy P --episodes N --seed S`` runs the N episodes (seeds S..S+N-1)
through the ROS stack twice, in one run: lockstep (the reference: deterministic, the same
actions as the in-process loop) and real time (the sim executes streamed plans at its own 50 Hz,
the policy replans ahead). The noise of a step is a function of (seed, step) alone, so both modes
draw the same noise. It prints, per mode: success with its 95 % Wilson interval, missed steps
(steps no plan covered), the sim's tick period p50 / p99 / max, and the age of the observation a
new plan came from when it took over (chunk age at switch). Targets (issue 16, a quiet 2-core
machine, compact ACT, NORMAL noise, recording on): missed <= 0.1 %, tick p99 <= 22 ms,
real-time success inside lockstep's interval.
"""

from __future__ import annotations

import argparse
import itertools
import math
import tempfile
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Final

import numpy as np

from acorn import exit_codes
from acorn.deploy.modes import DEFAULT_RENDER, RENDER_PLACES, RenderPlace
from acorn.deploy.scheduling import BACKGROUND_NICENESS, BACKGROUND_SCHEDULER, DEFAULT_PRIORITY, SCHEDULERS, Scheduler
from acorn.launcher.config import POLICY_MARGIN_STEPS, UNPRIVILEGED
from acorn.launcher.options import unprivileged_words
from acorn.launcher.processes import DEFAULT_SESSIONS, SESSIONS, Sessions
from acorn.payloads import EpisodeEvent
from acorn.task import EPISODE_STEPS, IMAGE_SIZE

#: camera rate [Hz] -> the sim's image_period at 50 Hz control.
CAMERA_RATES: dict[int, int] = {50: 1, 25: 2, 10: 5}
TARGET_P99_MS = 22.0
TARGET_MISSED_FRACTION = 0.001


@dataclass
class ModeResult:
    """The episodes of one mode, from the sim's end events."""

    mode: str
    successes: list[bool] = field(default_factory=list)
    steps: list[int] = field(default_factory=list)
    missed: list[int] = field(default_factory=list)
    period_p50_ms: list[float] = field(default_factory=list)
    period_p99_ms: list[float] = field(default_factory=list)
    period_max_ms: list[float] = field(default_factory=list)
    switch_age_p50_ms: list[float] = field(default_factory=list)
    switch_age_max_ms: list[float] = field(default_factory=list)
    rejected: list[int] = field(default_factory=list)
    priorities: list[int] = field(default_factory=list)  # the sim's SCHED_FIFO priority in force (0: none)
    invalid: list[str] = field(default_factory=list)  # episodes that ended but whose bag is not whole

    def add(self, end: dict[str, str]) -> None:
        ended = EpisodeEvent.parse(end)
        number = ended.number
        self.successes.append(ended.success)
        self.steps.append(ended.steps)
        self.missed.append(int(end.get("missed_commands", 0)))
        self.period_p50_ms.append(number("period_p50_ms"))
        self.period_p99_ms.append(number("period_p99_ms"))
        self.period_max_ms.append(number("period_max_ms"))
        self.switch_age_p50_ms.append(number("switch_age_p50_ms"))
        self.switch_age_max_ms.append(number("switch_age_max_ms"))
        self.rejected.append(int(end.get("rejected_trajectories", end.get("rejected_commands", 0))))
        self.priorities.append(int(end.get("sched_priority", 0)))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--policy", default="expert", help="checkpoint folder or 'expert' (default expert)")
    parser.add_argument("--episodes", type=int, default=50, help="episodes per mode (default 50)")
    parser.add_argument("--seed", type=int, default=1000, help="seed of the first episode (default 1000)")
    parser.add_argument("--noise", default="normal", help="noise preset (default normal)")
    parser.add_argument("--image-size", type=int, nargs=2, default=IMAGE_SIZE, metavar=("H", "W"),
                        help="camera frame size [px]")
    parser.add_argument("--max-steps", type=int, default=EPISODE_STEPS, help="step limit per episode")
    parser.add_argument(
        "--camera-rate", type=int, choices=sorted(CAMERA_RATES, reverse=True), default=50,
        help="real time: camera frames per second (default 50: every step); lockstep keeps the launcher's choice",
    )
    parser.add_argument("--cpu-threads", type=int, default=1, help="threads per node's numeric libraries (default 1)")
    parser.add_argument("--no-record", action="store_true", help="leave the safety monitor (bag recording) out")
    parser.add_argument(
        "--priorities", type=int, nargs="+", default=[DEFAULT_PRIORITY], metavar="P",
        help=f"real time: one run per sim SCHED_FIFO priority (0: normal scheduling); e.g. 0 {DEFAULT_PRIORITY} "
        f"compares them in one run (default {DEFAULT_PRIORITY})",
    )
    parser.add_argument(
        "--background-nice", type=int, nargs="+", default=None, metavar="N",
        help="real time: one run per nice value of the policy, noise and monitor nodes (0: all equal to the "
        f"sim); e.g. 0 10 compares them in one run (default {BACKGROUND_NICENESS})",
    )
    parser.add_argument(
        "--background-scheduler", nargs="+", choices=SCHEDULERS, default=None,
        metavar="|".join(SCHEDULERS),
        help="real time: one run per Linux scheduling policy of the policy, noise and monitor nodes (idle: "
        f"SCHED_IDLE, needs no privilege); e.g. normal idle compares them in one run (default {BACKGROUND_SCHEDULER})",
    )
    parser.add_argument(
        "--render", nargs="+", choices=RENDER_PLACES, default=None, metavar="|".join(RENDER_PLACES),
        help="real time: one run per place the sim renders the camera: in its control tick, or off the tick's "
        "path on a thread or in a process of its own (the sim's render); tick process compares them in one run "
        f"(default {DEFAULT_RENDER})",
    )
    parser.add_argument(
        "--sessions", nargs="+", choices=SESSIONS, default=None, metavar="|".join(SESSIONS),
        help="real time: one run per way the launcher starts the nodes: each leading a session (autogroup) of its "
        f"own, or all in the launcher's (default {DEFAULT_SESSIONS})",
    )
    parser.add_argument(
        "--time-slice-ms", type=float, nargs="+", default=[0.0], metavar="MS",
        help="real time: one run per CPU time slice the sim asks Linux's fair scheduler for (0: the kernel's own); "
        "e.g. 0 10 compares them in one run (default 0)",
    )
    parser.add_argument(
        "--margin-steps", type=int, nargs="+", default=[POLICY_MARGIN_STEPS], metavar="N",
        help="real time: one run per lead the policy keeps on top of its inference latency's p99 when it asks for "
        f"the next chunk (default {POLICY_MARGIN_STEPS}, the policy node's)",
    )
    parser.add_argument(
        "--unprivileged", action="store_true",
        help=f"real time without privileges: {unprivileged_words()} in every real-time arm (acorn run's "
        "--unprivileged); an option given on its own wins",
    )
    parser.add_argument("--out", type=Path, default=None, help="folder for logs and bags (default: a temporary one)")


@dataclass(frozen=True)
class Arm:
    """One real-time configuration of a run: the sim's SCHED_FIFO priority, the policy, noise and
    monitor nodes' nice value and scheduling policy, where the camera is rendered, the nodes'
    sessions, the sim's CPU time slice and the policy's replanning margin."""

    priority: int = 0
    nice: int = BACKGROUND_NICENESS
    scheduler: Scheduler = BACKGROUND_SCHEDULER
    render: RenderPlace = DEFAULT_RENDER
    sessions: Sessions = DEFAULT_SESSIONS
    time_slice_ms: float = 0.0
    margin_steps: int = POLICY_MARGIN_STEPS


#: Each real-time option of the bench: its argparse name, the Arm field it sets, its label part.
_ARM_OPTIONS: Final = (
    ("priorities", "priority", " P{}"), ("background_nice", "nice", " n{}"), ("background_scheduler", "scheduler", " {}"),
    ("render", "render", " render-{}"), ("sessions", "sessions", " sessions-{}"),
    ("time_slice_ms", "time_slice_ms", " slice-{:g}ms"), ("margin_steps", "margin_steps", " margin-{}"),
)


def arms(args: argparse.Namespace) -> list[tuple[str, Arm]]:
    """Every combination of the real-time options given, each with its label (the priority always;
    an option given one value is left out of the labels)."""
    defaults = {f.name: f.default for f in fields(Arm)}
    given = [
        values if (values := getattr(args, option)) is not None  # None: an option --unprivileged may set
        else [UNPRIVILEGED[option] if args.unprivileged and option in UNPRIVILEGED else defaults[arm_field]]
        for option, arm_field, _ in _ARM_OPTIONS
    ]
    labelled = []
    for values in itertools.product(*given):
        arm = Arm(**{field: value for (_, field, _), value in zip(_ARM_OPTIONS, values, strict=True)})
        label = "realtime" + "".join(
            part.format(value) for (option, _, part), value, choices in zip(_ARM_OPTIONS, values, given, strict=True)
            if option == "priorities" or len(choices) > 1
        )
        labelled.append((label, arm))
    return labelled


def run_mode(args: argparse.Namespace, mode: str, work: Path, arm: Arm = Arm(), label: str | None = None) -> ModeResult:
    """All episodes of ``mode`` through one stack (real time: as ``arm`` says)."""
    from acorn.launcher.config import RunConfig
    from acorn.launcher.outcome import StackError
    from acorn_ros.launcher.stack import Stack

    label = label or (mode if mode == "lockstep" else f"{mode} P{arm.priority}")
    folder = label.replace(" ", "_")
    config = RunConfig(
        policy=args.policy, noise=args.noise, episodes=args.episodes, seed=args.seed, mode=mode,  # type: ignore[arg-type]
        image_size=(args.image_size[0], args.image_size[1]), max_steps=args.max_steps, record=not args.no_record,
        bag_dir=work / "bags" / folder, cpu_threads=args.cpu_threads,
        image_period=CAMERA_RATES[args.camera_rate] if mode == "realtime" else None,
        realtime_priority=arm.priority, background_nice=arm.nice, background_scheduler=arm.scheduler,
        render=arm.render, sessions=arm.sessions, time_slice_ms=arm.time_slice_ms,
        margin_steps=arm.margin_steps,
    )
    result = ModeResult(label)
    with Stack(config, log_dir=work / folder) as stack:
        for index in range(args.episodes):
            outcome = stack.run_episode(index)
            if not outcome.end_event:  # the loop itself failed: nothing of the episode to count
                raise StackError(f"{label} episode {index} (seed {outcome.seed}) has no end: {outcome.reason} "
                                 f"(logs in {work / folder})")
            result.add(outcome.end_event)
            if not outcome.valid:  # ended, but its bag is not whole: counted, and said
                result.invalid.append(f"seed {outcome.seed}: {outcome.reason}")
            print(f"  {label} seed {outcome.seed}: {'success' if outcome.success else 'fail'}, {outcome.steps} steps, "
                  f"missed {result.missed[-1]}, tick p99 {result.period_p99_ms[-1]:.1f} ms"
                  + (f", dropped frames {outcome.end_event.get('dropped_frames', '?')}" if arm.render != "tick" else "")
                  + ("" if outcome.valid else f" (INVALID: {outcome.reason})"), flush=True)
    return result


def _median(values: list[float]) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return float(np.median(finite)) if finite else math.nan


def _max(values: list[float]) -> float:
    finite = [v for v in values if math.isfinite(v)]
    return max(finite) if finite else math.nan


def table(results: list[ModeResult]) -> str:
    """One row per mode (the same seeds)."""
    from acorn.evaluation.statistics import wilson_interval

    width = max([17, *(len(r.mode) for r in results)])
    header = (f"{'mode':<{width}} {'success':>8} {'95% interval':>14} {'missed steps':>16} {'tick p50':>9} "
              f"{'p99 (worst ep)':>15} {'max':>7} {'chunk age p50':>14} {'age max':>8} {'refused':>8}")
    rows = [header]
    for r in results:
        n, k = len(r.successes), sum(r.successes)
        low, high = wilson_interval(k, n)
        steps, missed = sum(r.steps), sum(r.missed)
        rows.append(
            f"{r.mode:<{width}} {f'{k}/{n}':>8} {f'{low:.2f}-{high:.2f}':>14} "
            f"{f'{missed}/{steps} ({100 * missed / max(steps, 1):.1f}%)':>16} "
            f"{_median(r.period_p50_ms):>7.1f}ms {_max(r.period_p99_ms):>13.1f}ms {_max(r.period_max_ms):>5.1f}ms "
            f"{_median(r.switch_age_p50_ms):>12.1f}ms {_max(r.switch_age_max_ms):>6.1f}ms {sum(r.rejected):>8}"
        )
    return "\n".join(rows)


def verdict(lockstep: ModeResult, realtime: ModeResult) -> str:
    """The issue's targets, met or not, from this run."""
    from acorn.evaluation.statistics import wilson_interval

    steps = max(sum(realtime.steps), 1)
    missed = sum(realtime.missed) / steps
    p99 = _max(realtime.period_p99_ms)
    low, high = wilson_interval(sum(lockstep.successes), len(lockstep.successes))
    rate = sum(realtime.successes) / max(len(realtime.successes), 1)
    checks = [
        f"missed {100 * missed:.2f} % ({'meets' if missed <= TARGET_MISSED_FRACTION else 'above'} 0.1 %)",
        f"tick p99 {p99:.1f} ms ({'meets' if p99 <= TARGET_P99_MS else 'above'} {TARGET_P99_MS:.0f} ms)",
        f"real-time success {rate:.2f} ({'inside' if low <= rate <= high else 'outside'} lockstep's {low:.2f}-{high:.2f})",
    ]
    return "targets: " + "; ".join(checks)


def run(args: argparse.Namespace) -> int:
    work = Path(args.out) if args.out is not None else Path(tempfile.mkdtemp(prefix="acorn-bench-realtime-"))
    seeds = f"{args.seed}..{args.seed + args.episodes - 1}"
    print(f"policy {args.policy}, noise {args.noise}, seeds {seeds}, {args.image_size[0]}x{args.image_size[1]}, "
          f"camera {args.camera_rate} Hz in real time, recording {'off' if args.no_record else 'on'}", flush=True)
    lockstep = run_mode(args, "lockstep", work)
    runs = arms(args)
    realtimes = [run_mode(args, "realtime", work, arm, label) for label, arm in runs]
    print(table([lockstep, *realtimes]))
    for result in (lockstep, *realtimes):
        for line in result.invalid:
            print(f"INVALID {result.mode} {line}")
    for result, (_label, arm) in zip(realtimes, runs, strict=True):
        if arm.priority and not all(p == arm.priority for p in result.priorities):
            print(f"warning: {result.mode}: the sim ran under normal scheduling (not permitted to use SCHED_FIFO; "
                  "see the sim's log)")
        print(f"{result.mode}: {verdict(lockstep, result)}")
    print(f"(node logs and bags in {work})")
    return exit_codes.SOME_SKIPPED if any(result.invalid for result in (lockstep, *realtimes)) else exit_codes.OK
