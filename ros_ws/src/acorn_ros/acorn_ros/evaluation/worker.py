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
    return _TaskRun(task, options, progress).run()


class _TaskRun:
    """One task's seeds through as many stack bring-ups as it takes (at most 1 + MAX_RESTARTS)."""

    def __init__(self, task: Task, options: WorkerOptions, progress: Any) -> None:
        self.task, self.options, self.progress = task, options, progress
        self.result = TaskResult(task=task.name)
        self.result.transfer = resolve_transfer(options)
        self.staging = Path(tempfile.mkdtemp(prefix="acorn-eval-bags-")) if self.result.transfer == "bytes" else None
        self.bag_dir = self.staging if self.staging is not None else bag_folder(options.out, task.policy.label, task.noise)
        self.logs = log_folder(options.out, task) if self.staging is None else self.staging.parent / f"{self.staging.name}-logs"
        self.remaining = list(task.seeds)

    def run(self) -> TaskResult:
        from acorn.launcher.outcome import NodeDied, StackError
        from acorn_ros.runtime import EXIT_CONFIG_ERROR

        started = time.monotonic()
        bring_ups = 0
        while self.remaining and bring_ups <= MAX_RESTARTS:
            bring_ups += 1
            self.move_leftovers_aside(bring_ups)
            try:
                self.run_on_a_stack(bring_ups)
            except StackError as failure:
                self.result.error = str(failure)
                if isinstance(failure, NodeDied) and failure.process.returncode() == EXIT_CONFIG_ERROR:
                    break  # a node refused its parameters (bad checkpoint, ...): another try would too
            except Exception as failure:  # noqa: BLE001 - anything else ends the task; its seeds are reported
                self.result.error = "".join(traceback.format_exception_only(failure)).strip()
                break
        self.report_never_run()
        self.collect_bags()
        self.result.wall_s = time.monotonic() - started
        return self.result

    def report(self, entry: dict[str, Any]) -> None:
        """Keep ``entry`` in the result and hand it to ``progress`` (best effort)."""
        self.result.outcomes.append(entry)
        if self.progress is None:
            return
        try:
            (self.progress.put if hasattr(self.progress, "put") else self.progress)(entry)
        except Exception:  # noqa: BLE001 - progress is best effort; the result carries everything
            pass

    def move_leftovers_aside(self, bring_up: int) -> None:
        """A failed bring-up or reset, or a worker that died running this task's seeds before (the
        backend retries them on a fresh worker), may have left a partial bag of a seed to run."""
        for seed in self.remaining:
            for leftover in sorted(self.bag_dir.glob(bag_pattern(seed))):
                aside_root = self.options.out if self.staging is None else Path(f"{self.staging}-aside")
                move_aside(leftover, aside_root, label=self.task.policy.label, noise=self.task.noise,
                           reason=f"left by an earlier attempt at seed {seed} (bring-up {bring_up} of task "
                                  f"{self.task.name})")

    def run_on_a_stack(self, bring_up: int) -> None:
        """Bring a stack up and run the seeds left until one episode is invalid (a stalled loop, a
        failed recording, a dead node: a fresh stack runs the rest). An episode's bag is read back
        (check_bag) while the next episode runs, and the episode reported once that is done
        (looked at every 0.5 s of the next one); the bag was finalised before the next reset."""
        from acorn.launcher.outcome import NodeDied
        from acorn_ros.launcher.stack import Stack

        config = task_run_config(self.task, self.options, self.remaining, self.bag_dir)
        up_started = time.monotonic()
        with Stack(config, log_dir=self.logs / f"stack{bring_up}") as stack:
            self.result.stack_up_s.append(time.monotonic() - up_started)
            pending: tuple[int, Any, float] | None = None
            broken = False  # a reported episode was invalid

            def settle_pending(wait: bool) -> None:
                nonlocal pending, broken
                if pending is not None and (wait or stack.check_done(pending[1])):
                    broken = not self.settle(stack, *pending) or broken
                    pending = None

            try:
                for index, seed in enumerate(list(self.remaining)):
                    episode_started = time.monotonic()
                    try:
                        outcome = stack.run_episode(index, lambda _step: settle_pending(False), defer_check=True)
                    except NodeDied as died:
                        settle_pending(True)
                        self.node_died(seed, died, time.monotonic() - episode_started)
                        break
                    current = (seed, outcome, time.monotonic() - episode_started)
                    settle_pending(True)
                    if broken or not (outcome.valid and outcome.seed == seed):
                        self.settle(stack, *current)
                        break
                    pending = current
            finally:
                settle_pending(True)

    def settle(self, stack: Any, seed: int, outcome: Any, wall_time_s: float) -> bool:
        """Report ``outcome`` once its bag's read-back is done; whether it is valid."""
        stack.finish_check(outcome)
        valid = outcome.valid and outcome.seed == seed
        reason = outcome.reason if outcome.seed == seed else f"the sim ran seed {outcome.seed}, expected {seed}"
        entry = outcome_entry(
            self.task, seed, valid=valid, success=outcome.success, max_reward=outcome.max_reward,
            steps=outcome.steps, wall_time_s=wall_time_s, sim_wall_time_s=outcome.wall_time_s,
            reason=reason, episode_id=outcome.episode_id,
        )
        if outcome.pause_note:  # valid, but a node stood still: the ledger and the progress line say so
            entry["pause"] = outcome.pause_note
        if not valid:  # the logs may stay on a remote machine: what they said travels with the entry
            entry["node_logs"] = {name: p.log_tail(LOG_TAIL_LINES) for name, p in stack.processes.items()}
        self.report(entry)
        self.remaining.remove(seed)
        return bool(valid)

    def node_died(self, seed: int, died: Any, wall_time_s: float) -> None:
        process = died.process
        reason = f"node {process.name} died (exit {process.returncode()}); log {process.log_path}"
        self.report(outcome_entry(self.task, seed, reason=reason, wall_time_s=wall_time_s))
        self.remaining.remove(seed)

    def report_never_run(self) -> None:
        """The seeds the stack could not be brought up (again) for."""
        for seed in self.remaining:
            self.report(outcome_entry(self.task, seed, reason=f"not run: {self.result.error or 'the stack could not start'}"))

    def collect_bags(self) -> None:
        """The stacks are stopped: every bag is finalised now. Each outcome names its bag; with the
        bytes transfer the bags travel back in the result and the staging folder goes."""
        for entry in self.result.outcomes:
            bags = sorted(self.bag_dir.glob(bag_pattern(entry["seed"])))
            if bags:
                entry["bag"] = str(bags[-1])
                if self.staging is not None:
                    self.result.bag_tars[entry["seed"]] = _tar_bag(bags[-1])
        if self.staging is not None:  # logs and leftovers stay beside it
            shutil.rmtree(self.staging, ignore_errors=True)
