"""One task of a sweep: what it is given, what it hands back, and the stack configuration it runs.

A task is a batch of consecutive seeds of one condition through the full ROS stack. The function
that runs it, the ROS package's task runner (a :data:`TaskRunner`), is on the ROS
side; ``acorn eval`` hands it to the backends, which run it in a spawned local process or as a
Ray task. Bags go straight into the condition's folder of the shared ``--out``
(``transfer="shared"``) or into a temporary folder whose bags come back as tar bytes
(``transfer="bytes"``, for workers that do not see ``--out``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from acorn.evaluation.plan import Task
from acorn.launcher.config import RunConfig

Transfer = Literal["shared", "bytes", "auto"]
TOKEN_FILE = ".sweep-token"
Progress = Callable[[dict[str, Any]], None]


@dataclass(frozen=True)
class WorkerOptions:
    """What every task of a sweep shares (picklable: it travels to worker processes).

    ``stack``: the run configuration every task starts from (image size, mode, step limit,
    references, timeouts, threads per node); a task sets its policy, noise, seeds and bag folder.
    """

    out: Path
    stack: RunConfig = field(default_factory=RunConfig)
    transfer: Transfer = "shared"
    token: str = ""  # contents of <out>/.sweep-token; "auto" transfer: shared if this worker reads it


def resolve_transfer(options: WorkerOptions) -> Literal["shared", "bytes"]:
    """``auto``: ``shared`` when this worker sees the driver's ``--out`` (its token file), else ``bytes``."""
    if options.transfer != "auto":
        return options.transfer
    try:
        seen = (Path(options.out) / TOKEN_FILE).read_text().strip()
    except OSError:
        return "bytes"
    return "shared" if options.token and seen == options.token else "bytes"


@dataclass
class TaskResult:
    """What a task hands back: one outcome per seed, the stacks' bring-up times, bag bytes."""

    task: str
    outcomes: list[dict[str, Any]] = field(default_factory=list)
    stack_up_s: list[float] = field(default_factory=list)
    wall_s: float = 0.0
    bag_tars: dict[int, bytes] = field(default_factory=dict)  # transfer="bytes": seed -> tar of its bag
    error: str = ""
    transfer: str = "shared"


#: Lines of each node's log an invalid episode's entry carries.
LOG_TAIL_LINES = 20


def outcome_entry(task: Task, seed: int, **values: Any) -> dict[str, Any]:
    """One seed's outcome as a task reports it (invalid and empty unless ``values`` say otherwise)."""
    base: dict[str, Any] = {
        "task": task.name, "policy": task.policy.label, "noise": task.noise, "seed": seed, "valid": False,
        "success": False, "max_reward": 0, "steps": 0, "wall_time_s": 0.0, "reason": "", "bag": "",
    }
    base.update(values)
    return base


def task_run_config(task: Task, options: WorkerOptions, seeds: list[int], bag_dir: Path) -> RunConfig:
    """The stack configuration that runs ``seeds`` (consecutive) of ``task``, recording into ``bag_dir``."""
    return dataclasses.replace(
        options.stack, policy=task.policy.checkpoint, noise=task.noise, episodes=len(seeds), seed=seeds[0],
        record=True, bag_dir=bag_dir,
    )


#: ``runner(task, options, progress, cancel)``: runs every seed of ``task`` (progress: a queue or
#: callable given each outcome; cancel: an event, set when the sweep was interrupted).
TaskRunner = Callable[["Task", WorkerOptions, Any, Any], TaskResult]
