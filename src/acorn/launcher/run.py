"""The launcher's main loop: bring the stack up, run the episodes, print the summary.

Exit codes: 0 when every episode ran to its end (success or not: that is a result), 1 when an
episode is invalid (a node died, the loop stalled) or the stack could not start, 130 after
Ctrl-C / SIGTERM (the nodes are stopped either way).
"""

from __future__ import annotations

import json
import signal
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict
from pathlib import Path
from typing import TextIO

from acorn.launcher.config import RunConfig
from acorn.launcher.stack import EpisodeOutcome, NodeDied, Stack, StackError

EXIT_OK = 0
EXIT_INVALID = 1
EXIT_INTERRUPTED = 130


@contextmanager
def sigterm_as_keyboard_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises KeyboardInterrupt (one clean-up path for both)."""

    def handler(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def episode_label(index: int, planned: int) -> str:
    """``"3/10"`` for episode index 2 of 10: what the progress lines and the table both show."""
    return f"{index + 1}/{planned}"


def summary_table(outcomes: list[EpisodeOutcome], planned: int) -> str:
    """The per-episode table and the success count over valid episodes."""
    rows = [f"{'episode':>7}  {'seed':>6}  {'result':<8}  {'reward':>6}  {'steps':>5}  {'steps/s':>7}  reason"]
    for o in outcomes:
        result = ("success" if o.success else "fail") if o.valid else "INVALID"
        rows.append(
            f"{episode_label(o.index, planned):>7}  {o.seed:>6}  {result:<8}  {o.max_reward:>6}  {o.steps:>5}  "
            f"{o.steps_per_s:>7.1f}  {o.reason}"
        )
    valid = [o for o in outcomes if o.valid]
    successes = sum(o.success for o in valid)
    rows.append(
        f"success {successes}/{len(valid)} valid episodes"
        + (f" ({planned - len(valid)} of {planned} not scored)" if len(valid) < planned else "")
    )
    return "\n".join(rows)


def run(
    config: RunConfig,
    *,
    log_dir: Path | None = None,
    summary_json: Path | None = None,
    out: TextIO = sys.stdout,
) -> int:
    """Run ``config.episodes`` episodes through the ROS stack; returns the exit code."""
    log_dir = Path(log_dir) if log_dir is not None else Path(tempfile.mkdtemp(prefix="acorn-run-"))
    outcomes: list[EpisodeOutcome] = []
    code = EXIT_OK
    error: str | None = None

    def say(text: str) -> None:
        print(text, file=out, flush=True)

    tty = out.isatty()
    with sigterm_as_keyboard_interrupt():
        try:
            say(f"starting {', '.join(config.nodes)} (logs: {log_dir})")
            started = time.monotonic()
            with Stack(config, log_dir=log_dir) as stack:
                say(f"stack up in ROS domain {stack.domain_id} after {time.monotonic() - started:.1f} s")
                for index in range(config.episodes):

                    def progress(step: int, index: int = index) -> None:
                        if tty:
                            print(f"\repisode {episode_label(index, config.episodes)}: step {step}", end="", file=out, flush=True)

                    try:
                        outcome = stack.run_episode(index, on_progress=progress)
                    except NodeDied as died:
                        outcomes.append(
                            EpisodeOutcome(index=index, seed=config.seed + index, reason=f"node {died.process.name} died")
                        )
                        raise
                    outcomes.append(outcome)
                    if tty:
                        print("\r", end="", file=out)
                    result = ("success" if outcome.success else "fail") if outcome.valid else "INVALID"
                    say(
                        f"episode {episode_label(index, config.episodes)} seed {outcome.seed}: {result}, reward "
                        f"{outcome.max_reward}, {outcome.steps} steps, {outcome.steps_per_s:.1f} steps/s ({outcome.reason})"
                    )
                    if not outcome.valid:
                        code = EXIT_INVALID
                        break
        except KeyboardInterrupt:
            code = EXIT_INTERRUPTED
            error = "interrupted; every node was stopped"
        except StackError as failure:
            code = EXIT_INVALID
            error = str(failure)
    if error is not None:
        print(f"acorn run: {error}", file=sys.stderr, flush=True)
    if outcomes:
        say(summary_table(outcomes, config.episodes))
    if summary_json is not None:
        Path(summary_json).write_text(
            json.dumps({"exit_code": code, "error": error, "episodes": [asdict(o) for o in outcomes]}, indent=2)
        )
    return code
