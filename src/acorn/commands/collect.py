"""``acorn collect``: record scripted-expert demonstrations into a dataset folder."""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from pathlib import Path

from acorn.task import DEFAULT_TASK, IMAGE_SIZE, TASK_NAMES


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "collect", help="record scripted-expert demonstrations (parquet + H.264, LeRobot-style layout)")
    parser.add_argument("--task", choices=TASK_NAMES, default=DEFAULT_TASK, help=f"ALOHA task (default {DEFAULT_TASK})")
    parser.add_argument("--episodes", type=int, default=50, help="successful episodes to write (default 50)")
    parser.add_argument("--out", type=Path, required=True, help="dataset folder to create")
    parser.add_argument("--seed", type=int, default=0,
                        help="first seed; seeds seed, seed+1, ... are tried in order (default 0)")
    parser.add_argument("--image-size", type=int, nargs=2, metavar=("H", "W"), default=IMAGE_SIZE,
                        help="top-camera frame size stored [px] (the sim's and the "
                             "deployed camera's; the policy down-samples it)")
    parser.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1),
                        help="worker processes rendering episodes (default: min(2, CPUs))")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing dataset at --out")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from acorn.data.collect import check_arguments, collect

    image_size = (args.image_size[0], args.image_size[1])
    check_arguments(args.out, episodes=args.episodes, seed=args.seed, image_size=image_size, workers=args.workers,
                    overwrite=args.overwrite)
    command = "acorn " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    bar = tqdm(total=args.episodes, desc="collect", unit="episode", disable=args.no_progress)

    def progress(written: int, failed: int) -> None:
        bar.n = written
        bar.set_postfix(failed=failed)
        bar.refresh()

    try:
        report = collect(args.out, episodes=args.episodes, seed=args.seed,
                         image_size=image_size, workers=args.workers,
                         overwrite=args.overwrite, command=command, progress=progress, task=args.task)
    finally:
        bar.close()
    print(f"wrote {report.episodes} episodes ({report.frames} frames) to {report.root} in "
          f"{report.seconds:.0f} s ({report.bytes_on_disk / 1e6:.1f} MB); "
          f"{len(report.failed_seeds)} failed replays of {report.attempts} attempts"
          + (f" (seeds {report.failed_seeds}, not in the dataset)" if report.failed_seeds else ""))
    return 0
