"""``acorn eval``: the evaluation sweep — every policy x noise level over the same seeds through the
full ROS stack, resumable, on local workers or Ray, scored into Table I with confidence intervals."""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from pathlib import Path

from acorn.evaluation.plan import DEFAULT_BATCH_SIZE
from acorn.launcher.config import RunConfig
from acorn.launcher.options import add_run_options, option_words, run_values
from acorn.noise import NOISE_PRESETS

#: The run configuration's fields a sweep's stacks take from the command line (the rest are per task).
STACK_OPTIONS = ("task", "image_size", "mode", "max_steps", "references", "startup_timeout_s", "stall_timeout_s", "composed")
DEFAULT_WORKERS = max(1, min(2, os.cpu_count() or 1))


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "eval",
        help="evaluation sweep: policies x noise levels x seeds through the ROS stack, Table I with CIs",
        description="Run every --policy under every --noise level for the same --episodes seeds (S..S+N-1; the "
        "noise of each step is a function of (seed, step), so every policy meets the same draws) through the "
        "four ROS nodes, W stacks in parallel (each in its own ROS domain), recording one bag per episode under "
        "OUT/bags/<policy>/<noise>/. Running the same command again resumes: finished episodes (complete, "
        "readable bags) are skipped, half-written ones moved to OUT/aside/ and redone. Writes OUT/report/: "
        "Table I in Markdown with 95% intervals (SR Wilson, means bootstrap), JSON, CSV, plots, the command, "
        "the machine and the throughput (control steps/s through the full stack, recording on).",
    )
    parser.add_argument("--policy", action="append", required=True, metavar="LABEL=CKPT",
                        help="a policy: report label and checkpoint folder (ours or LeRobot's), or expert=expert; "
                             "repeat for several")
    parser.add_argument("--noise", nargs="+", required=True, choices=list(NOISE_PRESETS), metavar="LEVEL",
                        help=f"noise levels ({', '.join(NOISE_PRESETS)})")
    parser.add_argument("--episodes", type=int, required=True, help="episodes per (policy, noise)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first episode (default 0)")
    parser.add_argument("--workers", type=int, default=DEFAULT_WORKERS,
                        help="stacks in parallel (local processes, or Ray tasks in flight); default "
                             f"{DEFAULT_WORKERS} (min(2, cores): on 2 cores 2 stacks gave 1.7x the steps/s of one)")
    parser.add_argument("--batch-size", type=int, default=DEFAULT_BATCH_SIZE,
                        help="episodes per task: one worker process and stack bring-up (~4 s, 6-7 CPU-s) per "
                             f"task (default {DEFAULT_BATCH_SIZE}; smaller when a sweep has too few episodes "
                             "to give every worker a task)")
    parser.add_argument("--backend", choices=("local", "ray"), default="local", help="default local")
    parser.add_argument("--address", default="",
                        help="Ray head address HOST:PORT (or 'auto') for --backend ray (default: none; --backend ray needs it)")
    parser.add_argument("--ray-transfer", choices=("auto", "shared", "bytes"), default="auto",
                        help="how Ray tasks deliver bags: shared (write into --out, which every node must see), "
                             "bytes (return them through Ray), auto (shared where a task sees --out; default)")
    parser.add_argument("--out", type=Path, required=True, help="sweep folder (bags, logs, report)")
    add_run_options(parser, STACK_OPTIONS)  # RunConfig's fields: type, default and help
    parser.add_argument("--no-plots", action="store_true", help="skip the plots in the report")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from acorn.evaluation.plan import PolicyEntry
    from acorn.evaluation.sweep import SweepConfig, run_sweep

    stack = RunConfig(**run_values(args, STACK_OPTIONS))
    config = SweepConfig(
        out=args.out, policies=tuple(PolicyEntry.parse(text) for text in args.policy), noises=tuple(args.noise),
        episodes=args.episodes, seed=args.seed, workers=args.workers, batch_size=args.batch_size,
        backend=args.backend, address=args.address, stack=stack, transfer=args.ray_transfer,
        plots=not args.no_plots,
    )
    from acorn_ros.evaluation.worker import run_task

    return run_sweep(config, runner=run_task, command=command_line(args, stack))


def canonical_command(args: argparse.Namespace, stack: RunConfig) -> str:
    """The sweep as one command with every option explicit (what re-runs or resumes it); ``stack``:
    the run configuration its options made."""
    words = ["acorn", "eval"]
    for text in args.policy:
        words += ["--policy", text]
    words += ["--noise", *args.noise, "--episodes", str(args.episodes), "--seed", str(args.seed),
              "--workers", str(args.workers), "--batch-size", str(args.batch_size), "--backend", args.backend]
    if args.backend == "ray":
        words += ["--address", args.address, "--ray-transfer", args.ray_transfer]
    words += ["--out", str(args.out), *option_words(stack, STACK_OPTIONS)]
    if args.no_plots:
        words.append("--no-plots")
    return shlex.join(words)


def command_line(args: argparse.Namespace, stack: RunConfig) -> str:
    """The command as typed (when run as ``acorn``) and its every-option-explicit form."""
    canonical = canonical_command(args, stack)
    if sys.argv and Path(sys.argv[0]).name == "acorn" and len(sys.argv) > 1 and sys.argv[1] == "eval":
        typed = shlex.join(["acorn", *sys.argv[1:]])
        return typed if typed == canonical else f"{typed}\n# the same with every option explicit:\n{canonical}"
    return canonical
