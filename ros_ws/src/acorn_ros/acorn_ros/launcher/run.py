"""The launcher's main loop: bring the stack up, run the episodes, print the summary.

Exit codes: 0 when every episode ran to its end (success or not: that is a result), 1 when an
episode is invalid (a node died, the loop stalled, its recording failed or its bag is not whole:
the run stops there) or the stack could not start, 130 after Ctrl-C / SIGTERM (the nodes are
stopped either way). A bad checkpoint or domain id is refused before anything starts (the ``acorn``
command's exit code 2). An episode whose bag holds fewer messages on a topic than its publisher
sent is flagged (``LOST``) in its line and the summary. The temporary log folder is removed after
a run that exits 0 (``log_dir`` given: always kept).
"""

from __future__ import annotations

import json
import shutil
import sys
import tempfile
import time
from dataclasses import asdict
from pathlib import Path
from typing import TextIO

from acorn import exit_codes
from acorn.launcher.config import RunConfig, check_policy
from acorn.launcher.outcome import EpisodeOutcome, NodeDied, StackError, check_bag
from acorn.launcher.processes import sigterm_as_keyboard_interrupt
from acorn_ros.launcher.stack import Stack

EXIT_OK, EXIT_INVALID, EXIT_INTERRUPTED = exit_codes.OK, exit_codes.INVALID, exit_codes.INTERRUPTED


def episode_label(index: int, planned: int) -> str:
    """``"3/10"`` for episode index 2 of 10: what the progress lines and the table both show."""
    return f"{index + 1}/{planned}"


def summary_table(outcomes: list[EpisodeOutcome], planned: int) -> str:
    """The per-episode table and the success count over valid episodes."""
    rows = [f"{'episode':>7}  {'seed':>6}  {'result':<8}  {'reward':>6}  {'steps':>5}  {'in bag':>6}  {'steps/s':>7}  reason"]
    for o in outcomes:
        in_bag = "-" if o.bag_steps is None else str(o.bag_steps)
        rows.append(
            f"{episode_label(o.index, planned):>7}  {o.seed:>6}  {result_word(o):<8}  {o.max_reward:>6}  {o.steps:>5}  {in_bag:>6}  "
            f"{o.steps_per_s:>7.1f}  {o.reason}" + (f"; LOST {o.lost_messages}" if o.lost_messages else "")
            + (f"; {o.pause_note}" if o.pause_note else "")
        )
    valid = [o for o in outcomes if o.valid]
    successes = sum(o.success for o in valid)
    rows.append(
        f"success {successes}/{len(valid)} valid episodes"
        + (f" ({planned - len(valid)} of {planned} not scored)" if len(valid) < planned else "")
    )
    lossy = [o for o in outcomes if o.lost_messages]
    if lossy:
        rows.append(f"LOST messages: {len(lossy)} episode bag(s) hold fewer messages than were sent (see 'LOST' above)")
    return "\n".join(rows)


def result_word(outcome: EpisodeOutcome) -> str:
    return ("success" if outcome.success else "fail") if outcome.valid else "INVALID"


def run(
    config: RunConfig,
    *,
    log_dir: Path | None = None,
    summary_json: Path | None = None,
    out: TextIO = sys.stdout,
) -> int:
    """Run ``config.episodes`` episodes through the ROS stack; returns the exit code.

    Raises:
        CheckpointError: the policy's checkpoint would not load (before anything is started).
    """
    check_policy(config)
    temporary_logs = log_dir is None
    log_dir = Path(log_dir) if log_dir is not None else Path(tempfile.mkdtemp(prefix="acorn-run-"))
    outcomes: list[EpisodeOutcome] = []
    code = EXIT_OK
    error: str | None = None

    def say(text: str) -> None:
        print(text, file=out, flush=True)

    tty = out.isatty()
    stack: Stack | None = None
    with sigterm_as_keyboard_interrupt():
        try:
            say(f"starting {', '.join(config.nodes)} (logs: {log_dir})")
            started = time.monotonic()
            stack = Stack(config, log_dir=log_dir)
            with stack:
                say(f"stack up in ROS domain {stack.domain_id} after {time.monotonic() - started:.1f} s")
                for index in range(config.episodes):

                    def progress(step: int, index: int = index) -> None:
                        if tty:
                            print(f"\repisode {episode_label(index, config.episodes)}: step {step}", end="", file=out, flush=True)

                    try:
                        outcome = stack.run_episode(index, on_progress=progress)
                    except NodeDied as died:
                        killed = stack.current or EpisodeOutcome(index=index, seed=config.seed + index)
                        killed.invalidate(f"node {died.process.name} died")
                        outcomes.append(killed)
                        raise
                    outcomes.append(outcome)
                    if tty:
                        print("\r", end="", file=out)
                    in_bag = "" if outcome.bag_steps is None else f" ({outcome.bag_steps} in its bag)"
                    say(
                        f"episode {episode_label(index, config.episodes)} seed {outcome.seed}: {result_word(outcome)}, reward "
                        f"{outcome.max_reward}, {outcome.steps} steps{in_bag}, {outcome.steps_per_s:.1f} steps/s "
                        f"({outcome.reason})" + (f"; LOST {outcome.lost_messages}" if outcome.lost_messages else "")
                        + (f"; {outcome.pause_note}" if outcome.pause_note else "")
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
    if stack is not None and config.record and outcomes and outcomes[-1].bag_steps is None:
        # A node died mid-episode: the stack is stopped and the monitor finalised what it had.
        last = outcomes[-1]
        if last.episode_id >= 0:
            check_bag(last, stack.bag_path(last), stack.recording_failure(last.episode_id))
    if error is not None:
        print(f"acorn run: {error}", file=sys.stderr, flush=True)
    if outcomes:
        say(summary_table(outcomes, config.episodes))
    if summary_json is not None:
        Path(summary_json).write_text(
            json.dumps({"exit_code": code, "error": error, "episodes": [asdict(o) for o in outcomes]}, indent=2)
        )
    if temporary_logs and code == EXIT_OK:
        shutil.rmtree(log_dir, ignore_errors=True)
    elif temporary_logs:
        print(f"acorn run: node logs kept in {log_dir}", file=sys.stderr, flush=True)
    return code
