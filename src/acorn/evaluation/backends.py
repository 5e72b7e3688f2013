"""Where the tasks of a sweep run: local worker processes, or an existing Ray cluster.

Both backends run the task runner they are given (``acorn eval``:
:func:`acorn_ros.evaluation.worker.run_task`, a module-level function so that it pickles by
name into spawned processes and Ray workers) and hand every
:class:`~acorn.evaluation.worker.TaskResult` to ``on_result`` as it completes, and every episode
outcome to ``on_progress`` as it happens (through a queue the workers put into). Neither decides
anything about the sweep: which seeds to run is the planner's, what is finished is the bags'.

* ``local``: ``workers`` spawned processes (``ProcessPoolExecutor``, one fresh process per task,
  so every task starts with a clean rclpy). Each task's stack leases its own ROS domain. A
  process (not a thread) per stack matters: the node processes are bound to the life of the
  thread that started them (Linux's parent-death signal).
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
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any

from acorn.errors import ConfigError
from acorn.evaluation.plan import Task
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
        except (EOFError, OSError, BrokenPipeError):
            return
        on_progress(item)


def run_local(tasks: Sequence[Task], options: WorkerOptions, *, runner: TaskRunner, workers: int,
              on_result: OnResult, on_progress: OnProgress) -> None:
    """Run ``tasks`` in ``workers`` local processes (see the module docstring)."""
    if workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}")
    context = multiprocessing.get_context("spawn")
    with context.Manager() as manager:
        progress = manager.Queue()
        cancel = manager.Event()  # set on interrupt: a task a new worker takes up after it does nothing
        stop = threading.Event()
        drainer = threading.Thread(target=_drain, args=(progress, on_progress, stop), daemon=True)
        drainer.start()
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=context, max_tasks_per_child=1)
        try:
            futures: dict[Future[TaskResult], Task] = {
                pool.submit(runner, task, options, progress, cancel): task for task in tasks
            }
            pending = set(futures)
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    task = futures[future]
                    try:
                        result = future.result()
                    except Exception as error:  # noqa: BLE001 - a dead worker process, a pickling error
                        result = failed_result(task, f"{type(error).__name__}: {error}")
                    on_result(task, result)
        except KeyboardInterrupt:
            cancel.set()
            for future in futures:
                future.cancel()
            # Ctrl-C reaches the workers too (one process group); SIGTERM or a signal to the
            # driver alone does not: pass it on so every worker stops its stack now. SIGTERM,
            # which workers treat like Ctrl-C: a sweep started in the background (nohup, `&`)
            # has SIGINT ignored in every process it starts.
            for process in list(getattr(pool, "_processes", {}).values()):
                if process.is_alive():
                    os.kill(process.pid, signal.SIGTERM)
            raise
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
            stop.set()
            drainer.join(timeout=2.0)
            while True:  # outcomes put just before the end
                try:
                    on_progress(progress.get_nowait())
                except (queue_module.Empty, EOFError, OSError):
                    break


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
