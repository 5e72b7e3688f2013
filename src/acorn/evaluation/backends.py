"""Where the tasks of a sweep run: local worker processes, or an existing Ray cluster.

Both backends run the task runner they are given (``acorn eval``:
the ROS package's task runner, a module-level function so that it pickles by
name into spawned processes and Ray workers) and hand every
:class:`~acorn.evaluation.worker.TaskResult` to ``on_result`` as it completes, and every episode
outcome to ``on_progress`` as it happens (through a queue the workers put into). Neither decides
anything about the sweep: which seeds to run is the planner's, what is finished is the bags'.

* ``local``: at most ``workers`` spawned processes at once, one fresh process per task, so every
  task starts with a clean rclpy and a worker that dies or hangs costs only its own task (its
  seeds left are retried on a fresh worker, :data:`MAX_TASK_TRIES`). Each task's stack leases
  its own ROS domain. A process (not a thread) per stack matters: the node processes are bound
  to the life of the thread that started them (Linux's parent-death signal), and the workers to
  the driver's.
* ``ray``: one Ray task per episode batch on the cluster at ``address`` (``ray start --head``
  elsewhere, or ``auto``), at most ``workers`` in flight; Ray places them. Tasks are not
  retried by Ray (``max_retries=0``): a lost task's episodes are reported invalid and a resumed
  sweep runs them again, rather than a retry racing the half-written bags of the first try.
"""

from __future__ import annotations

import multiprocessing
import os
import queue as queue_module
import signal
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from acorn.errors import ConfigError
from acorn.evaluation.plan import Task, bag_folder, bag_pattern
from acorn.evaluation.worker import TaskResult, TaskRunner, WorkerOptions

OnResult = Callable[[Task, TaskResult], None]
OnProgress = Callable[[dict[str, Any]], None]
BACKENDS = ("local", "ray")


def failed_result(task: Task, error: str) -> TaskResult:
    """A task that returned nothing (its worker died): every seed invalid, with the reason."""
    result = TaskResult(task=task.name, error=error)
    for seed in task.seeds:
        result.outcomes.append({
            "task": task.name, "policy": task.policy.label, "noise": task.noise, "seed": seed, "valid": False,
            "success": False, "max_reward": 0, "steps": 0, "wall_time_s": 0.0, "bag": "",
            "reason": f"task failed: {error}",
        })
    return result


def _drain(source: Any, on_progress: OnProgress, stop: threading.Event) -> None:
    while not stop.is_set():
        try:
            item = source.get(timeout=0.2)
        except queue_module.Empty:
            continue
        except (EOFError, OSError, BrokenPipeError, ValueError):
            return
        on_progress(item)


#: Tries of a task whose worker process died or hung (the first included), then its seeds left are invalid.
MAX_TASK_TRIES = 3
#: A worker that reports no episode for this long is taken as hung, killed and its task retried
#: (the stack's own stall timeout, 60 s by default, ends a stalled episode long before).
DEFAULT_WATCHDOG_S = 600.0


def _die_with_parent() -> None:
    """Linux's parent-death signal: SIGTERM when the driver dies (a SIGKILL leaves no time to stop us)."""
    import ctypes  # noqa: PLC0415

    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except OSError:
        pass


def _worker_main(runner: TaskRunner, task: Task, options: WorkerOptions, progress: Any, cancel: Any,
                 results: Any) -> None:
    """A worker process: run one task and send its result (or the error) back through ``results``."""
    _die_with_parent()
    if os.getppid() == 1:  # the driver died before the signal was armed
        return
    try:
        result = runner(task, options, progress, cancel)
    except KeyboardInterrupt:
        return
    except Exception as error:  # noqa: BLE001 - reported as the task's error, its seeds invalid
        result = failed_result(task, f"{type(error).__name__}: {error}")
    results.send(result)
    results.close()


@dataclass
class _Running:
    """A task in its worker process, and what the driver has heard from it."""

    task: Task
    process: Any
    results: Any  # the driver's end of the result pipe
    tries: int
    last_heard: float
    heard: dict[int, dict[str, Any]] = field(default_factory=dict)  # seed -> outcome reported so far


def _receive(results: Any) -> TaskResult | None:
    """The worker's result if it has sent one (None while it has not, or when it died first)."""
    try:
        return results.recv() if results.poll() else None
    except (EOFError, OSError):
        return None


def _split_after_death(running: _Running, out: Any, why: str) -> tuple[TaskResult, Task | None]:
    """The outcomes a dead worker reported before it died (their bags are on disk: local workers
    share ``--out``), and a task of the seeds it left, to try again on a fresh worker."""
    result = TaskResult(task=running.task.name, error=why)
    folder = bag_folder(out, running.task.policy.label, running.task.noise)
    for seed in running.task.seeds:
        if seed in running.heard:
            entry = dict(running.heard[seed])
            bags = sorted(folder.glob(bag_pattern(seed)))
            entry["bag"] = str(bags[-1]) if bags else ""
            result.outcomes.append(entry)
    left = tuple(seed for seed in running.task.seeds if seed not in running.heard)
    if not left:
        return result, None
    return result, Task(index=running.task.index, policy=running.task.policy, noise=running.task.noise, seeds=left)


def run_local(tasks: Sequence[Task], options: WorkerOptions, *, runner: TaskRunner, workers: int,
              on_result: OnResult, on_progress: OnProgress, watchdog_s: float = DEFAULT_WATCHDOG_S,
              max_tries: int = MAX_TASK_TRIES) -> None:
    """Run ``tasks`` in at most ``workers`` local processes at once, a fresh one per task.

    Each task's worker is a spawned process of its own, so one that dies (SIGKILL, the OOM
    killer) or hangs costs only its own task: the episodes it reported stay (their bags are
    checked as any others), the seeds it left are tried again on a fresh worker, at most
    ``max_tries`` times in all, then reported invalid with the reason. A worker silent for
    ``watchdog_s`` is killed and handled the same way. Workers die with the driver (Linux's
    parent-death signal), so a killed ``acorn eval`` leaves no stack recording behind it.
    """
    if workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}")
    context = multiprocessing.get_context("spawn")
    progress = context.Queue()
    cancel = context.Event()  # set on interrupt: a worker that has not started its task does nothing
    running: dict[str, _Running] = {}
    lock = threading.Lock()

    def heard(item: dict[str, Any]) -> None:
        with lock:
            entry = running.get(str(item.get("task", "")))
            if entry is not None:
                entry.heard[int(item["seed"])] = item
                entry.last_heard = time.monotonic()
        on_progress(item)

    stop = threading.Event()
    drainer = threading.Thread(target=_drain, args=(progress, heard, stop), daemon=True)
    drainer.start()
    waiting: list[tuple[Task, int]] = [(task, 1) for task in tasks]
    try:
        while waiting or running:
            while waiting and len(running) < workers:
                task, tries = waiting.pop(0)
                receive, send = context.Pipe(duplex=False)
                process = context.Process(target=_worker_main, args=(runner, task, options, progress, cancel, send),
                                          name=f"acorn-eval-worker {task.name}", daemon=False)
                process.start()
                send.close()
                with lock:
                    running[task.name] = _Running(task, process, receive, tries, time.monotonic())
            time.sleep(0.2)
            for name, entry in list(running.items()):
                alive = entry.process.is_alive()  # before the poll: a result sent just before exit is seen
                result = _receive(entry.results)
                silent = time.monotonic() - entry.last_heard
                if result is None and alive and silent < watchdog_s:
                    continue
                if result is None and alive:  # hung: the watchdog's turn
                    entry.process.kill()
                    why = f"worker made no progress for {silent:.0f} s (watchdog) and was killed"
                else:
                    why = f"worker process died (exit {entry.process.exitcode})"
                entry.process.join(timeout=10.0)
                entry.results.close()
                with lock:
                    del running[name]
                if result is not None:
                    on_result(entry.task, result)
                    continue
                time.sleep(0.3)  # the drainer may still hold the last outcomes it put
                partial, retry = _split_after_death(entry, options.out, why)
                if retry is not None and entry.tries < max_tries:
                    waiting.append((retry, entry.tries + 1))
                    partial.error = f"{why}; seeds {retry.seeds[0]}..{retry.seeds[-1]} go to a fresh worker"
                elif retry is not None:
                    partial.outcomes += failed_result(
                        retry, f"{why}, try {entry.tries} of {max_tries}: not run again").outcomes
                on_result(entry.task, partial)
    except KeyboardInterrupt:
        cancel.set()
        # Ctrl-C reaches the workers too (one process group); SIGTERM or a signal to the
        # driver alone does not: pass it on so every worker stops its stack now. SIGTERM,
        # which workers treat like Ctrl-C: a sweep started in the background (nohup, `&`)
        # has SIGINT ignored in every process it starts.
        for entry in running.values():
            if entry.process.is_alive():
                os.kill(entry.process.pid, signal.SIGTERM)
        raise
    finally:
        for entry in running.values():
            entry.process.join(timeout=60.0)
            if entry.process.is_alive():
                entry.process.kill()
                entry.process.join(timeout=5.0)
        stop.set()
        drainer.join(timeout=2.0)
        while True:  # outcomes put just before the end
            try:
                on_progress(progress.get_nowait())
            except (queue_module.Empty, EOFError, OSError, ValueError):
                break
        progress.close()


def run_ray(tasks: Sequence[Task], options: WorkerOptions, *, runner: TaskRunner, address: str, workers: int,
            on_result: OnResult, on_progress: OnProgress, cpus_per_task: float = 1.0) -> None:
    """Run ``tasks`` as Ray tasks on the cluster at ``address`` (see the module docstring)."""
    try:
        import ray
        from ray.util.queue import Queue
    except ImportError as error:
        raise ConfigError("--backend ray needs Ray: pip install ray==2.61.0 (requirements-core.txt)") from error
    if workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}")
    if not address:
        raise ConfigError("--backend ray needs --address HOST:PORT of a running Ray head (or 'auto')")
    started_here = not ray.is_initialized()
    if started_here:
        try:
            ray.init(address=address, log_to_driver=True)
        except Exception as error:  # noqa: BLE001 - ConnectionError, AuthenticationError, ValueError, ...
            raise ConfigError(
                f"cannot connect to the Ray cluster at {address!r}: {str(error).strip()} (is `ray start --head` "
                "running there? Ray 2.61 clusters use token auth: export the cluster's RAY_AUTH_TOKEN here too)"
            ) from error
    try:
        remote = ray.remote(num_cpus=cpus_per_task, max_retries=0)(runner)
        progress = Queue()
        waiting = list(tasks)
        in_flight: dict[Any, Task] = {}
        while waiting or in_flight:
            while waiting and len(in_flight) < workers:
                task = waiting.pop(0)
                in_flight[remote.remote(task, options, progress, None)] = task
            ready, _ = ray.wait(list(in_flight), num_returns=1, timeout=0.5)
            for item in progress.get_nowait_batch(progress.qsize()) if progress.qsize() else []:
                on_progress(item)
            for ref in ready:
                task = in_flight.pop(ref)
                try:
                    result = ray.get(ref)
                except Exception as error:  # noqa: BLE001 - RayTaskError, WorkerCrashedError, ...
                    first_line = str(error).splitlines()[0] if str(error) else ""
                    result = failed_result(task, f"{type(error).__name__}: {first_line}")
                on_result(task, result)
        for item in progress.get_nowait_batch(progress.qsize()) if progress.qsize() else []:
            on_progress(item)
    finally:
        if started_here:
            ray.shutdown()
