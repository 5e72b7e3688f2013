"""One task of a sweep through the full ROS stack: what every backend runs (:data:`acorn.evaluation.worker.TaskRunner`).

:func:`run_task` brings up the launcher's :class:`acorn_ros.launcher.stack.Stack` (four node
processes in a leased ROS domain, the monitor recording one bag per episode), runs the episodes
and returns one outcome per seed. A node that dies makes its episode invalid (reported, never
scored); the stack is then brought up again for the seeds left, at most :data:`MAX_RESTARTS`
times per task. A stalled episode is handled the same way.
"""

from __future__ import annotations

import io
import shutil
import tarfile
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any

from acorn.evaluation.plan import Task, bag_folder, bag_pattern, log_folder
from acorn.evaluation.resume import move_aside
from acorn.evaluation.worker import (
    LOG_TAIL_LINES,
    TaskResult,
    WorkerOptions,
    outcome_entry,
    resolve_transfer,
    task_run_config,
)

#: Stack bring-ups after the first, per task, when a node died or the loop stalled.
MAX_RESTARTS = 2


def _tar_bag(bag: Path) -> bytes:
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w") as archive:  # MCAP chunks are zstd already
        archive.add(bag, arcname=bag.name)
    return buffer.getvalue()


def run_task(task: Task, options: WorkerOptions, progress: Any = None, cancel: Any = None) -> TaskResult:
    """Run every seed of ``task`` (see :func:`_run_task`); SIGTERM stops it like Ctrl-C.

    ``cancel``: an event (``is_set()``); when it is set before the task starts (the sweep was
    interrupted after the pool had already queued this task) nothing is run.
    """
    from acorn.launcher.processes import sigterm_as_keyboard_interrupt

    if cancel is not None and cancel.is_set():
        return TaskResult(task=task.name)
    with sigterm_as_keyboard_interrupt():
        return _run_task(task, options, progress)


def _run_task(task: Task, options: WorkerOptions, progress: Any = None) -> TaskResult:
    """Run every seed of ``task``; never raises for an episode's failure (it becomes an outcome).

    ``progress``: an object with ``put(dict)`` (a queue) or a callable, given each outcome as it
    happens. KeyboardInterrupt propagates after the stack is stopped.
    """
    from acorn.environment import apply_defaults

    apply_defaults()  # before rclpy / mujoco are imported by the stack
    from acorn.launcher.outcome import NodeDied, StackError
    from acorn_ros.launcher.stack import Stack
    from acorn_ros.runtime import EXIT_CONFIG_ERROR

    def report(outcome: dict[str, Any]) -> None:
        if progress is None:
            return
        try:
            (progress.put if hasattr(progress, "put") else progress)(outcome)
        except Exception:  # noqa: BLE001 - progress is best effort; the result carries everything
            pass

    started = time.monotonic()
    result = TaskResult(task=task.name)
    transfer = resolve_transfer(options)
    result.transfer = transfer
    staging = Path(tempfile.mkdtemp(prefix="acorn-eval-bags-")) if transfer == "bytes" else None
    bag_dir = staging if staging is not None else bag_folder(options.out, task.policy.label, task.noise)
    logs = log_folder(options.out, task) if staging is None else staging.parent / f"{staging.name}-logs"
    remaining = list(task.seeds)
    bring_ups = 0
    while remaining and bring_ups <= MAX_RESTARTS:
        bring_ups += 1
        # A failed bring-up or reset, or a worker that died running this task's seeds before
        # (the backend retries them on a fresh worker), may have left a partial bag of a seed to run.
        for seed in remaining:
            for leftover in sorted(bag_dir.glob(bag_pattern(seed))):
                aside_root = options.out if staging is None else Path(f"{staging}-aside")
                move_aside(leftover, aside_root, label=task.policy.label, noise=task.noise,
                           reason=f"left by an earlier attempt at seed {seed} (bring-up {bring_ups} of task "
                                  f"{task.name})")
        config = task_run_config(task, options, remaining, bag_dir)
        up_started = time.monotonic()
        try:
            with Stack(config, log_dir=logs / f"stack{bring_ups}") as stack:
                result.stack_up_s.append(time.monotonic() - up_started)

                def settle(seed: int, outcome: Any, wall_time_s: float) -> bool:
                    """Report ``outcome`` once its bag's read-back is done; whether it is valid."""
                    stack.finish_check(outcome)
                    valid = outcome.valid and outcome.seed == seed
                    reason = outcome.reason if outcome.seed == seed else (
                        f"the sim ran seed {outcome.seed}, expected {seed}")
                    entry = outcome_entry(
                        task, seed, valid=valid, success=outcome.success, max_reward=outcome.max_reward,
                        steps=outcome.steps, wall_time_s=wall_time_s, sim_wall_time_s=outcome.wall_time_s,
                        reason=reason, episode_id=outcome.episode_id,
                    )
                    if outcome.pause_note:  # valid, but a node stood still: the ledger and the progress line say so
                        entry["pause"] = outcome.pause_note
                    if not valid:  # the logs may stay on a remote machine: what they said travels with the entry
                        entry["node_logs"] = {name: p.log_tail(LOG_TAIL_LINES) for name, p in stack.processes.items()}
                    result.outcomes.append(entry)
                    report(entry)
                    remaining.remove(seed)
                    return bool(valid)

                # An episode's bag is read back (check_bag) while the next episode runs, and the
                # episode reported once that is done (looked at every 0.5 s of the next one); the
                # bag was finalised before the next reset.
                pending: tuple[int, Any, float] | None = None
                broken = False  # a reported episode was invalid: a fresh stack runs the rest

                def settle_pending(wait: bool) -> None:
                    nonlocal pending, broken
                    if pending is not None and (wait or stack.check_done(pending[1])):
                        broken = not settle(*pending) or broken
                        pending = None

                try:
                    for index, seed in enumerate(list(remaining)):
                        episode_started = time.monotonic()
                        try:
                            outcome = stack.run_episode(index, lambda _step: settle_pending(False), defer_check=True)
                        except NodeDied as died:
                            settle_pending(True)
                            process = died.process
                            reason = f"node {process.name} died (exit {process.returncode()}); log {process.log_path}"
                            entry = outcome_entry(task, seed, reason=reason,
                                                  wall_time_s=time.monotonic() - episode_started)
                            result.outcomes.append(entry)
                            report(entry)
                            remaining.remove(seed)
                            break
                        current = (seed, outcome, time.monotonic() - episode_started)
                        settle_pending(True)
                        if broken or not (outcome.valid and outcome.seed == seed):
                            settle(*current)
                            break  # a stalled loop or a failed recording: bring a fresh stack up for the rest
                        pending = current
                finally:
                    settle_pending(True)
        except StackError as failure:
            result.error = str(failure)
            if isinstance(failure, NodeDied) and failure.process.returncode() == EXIT_CONFIG_ERROR:
                break  # a node refused its parameters (bad checkpoint, ...): another try would too
        except Exception as failure:  # noqa: BLE001 - anything else ends the task; its seeds are reported
            result.error = "".join(traceback.format_exception_only(failure)).strip()
            break
    for seed in remaining:  # never run: the stack could not be brought up (again)
        entry = outcome_entry(task, seed, reason=f"not run: {result.error or 'the stack could not start'}")
        result.outcomes.append(entry)
        report(entry)
    for entry in result.outcomes:  # the stacks are stopped: every bag is finalised now
        bags = sorted(bag_dir.glob(bag_pattern(entry["seed"])))
        if bags:
            entry["bag"] = str(bags[-1])
            if staging is not None:
                result.bag_tars[entry["seed"]] = _tar_bag(bags[-1])
    if staging is not None:  # its bags travel back as bytes; logs and leftovers stay beside it
        shutil.rmtree(staging, ignore_errors=True)
    result.wall_s = time.monotonic() - started
    return result
