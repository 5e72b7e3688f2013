"""Collect scripted-expert demonstrations into a dataset (the loop behind ``acorn collect``).

Each episode: ``plan_episode(seed)`` (mocap pass -> 14-D joint commands), then the plan is
replayed through the joint-position :class:`acorn.sim.AlohaSim` while every step is
recorded, so the stored actions are exactly what the joint sim executed. Episodes run the whole
plan (``end_on_success=False``, as ACT's scripted datasets do: a policy also learns to hold the
cube after the transfer). A replay that does not reach reward 4 is a failure: it is left out of
the dataset but counted (and its seed listed) in the manifest.

Seeds are tried in order ``seed, seed + 1, ...`` until ``episodes`` succeed (at most
``2 * episodes + 5`` attempts), so the dataset's episodes are the first successful seeds. With
``workers > 1`` episodes are rendered and encoded in worker processes (spawned, each with its own
sim and renderer); results are taken in seed order, so the dataset does not depend on timing.
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from acorn.data.writer import DatasetWriter, EpisodeRecorder, RecordedEpisode, check_target
from acorn.environment import apply_defaults
from acorn.errors import ConfigError, DatasetError
from acorn.task import DEFAULT_TASK, IMAGE_SIZE, TASK_NAMES

FPS = 50  # 1 / acorn.sim.DT


@dataclass(frozen=True)
class CollectReport:
    """What a collection did."""

    root: Path
    episodes: int
    frames: int
    attempts: int
    failed_seeds: list[int]
    seconds: float
    bytes_on_disk: int


@dataclass(frozen=True)
class _Failure:
    seed: int
    reason: str


# -- worker side ------------------------------------------------------------------------------
_SIM = None  # one sim per process, built on first use


def _sim(image_size: tuple[int, int], max_steps: int, task: str):  # type: ignore[no-untyped-def]
    global _SIM  # noqa: PLW0603 - a per-process renderer is expensive to build
    from acorn.sim import AlohaSim, SimConfig  # noqa: PLC0415

    config = SimConfig(task=task, image_height=image_size[0], image_width=image_size[1], max_steps=max_steps,
                       end_on_success=False, render_images=True)
    if _SIM is None or _SIM.config != config:
        if _SIM is not None:
            _SIM.close()
        _SIM = AlohaSim(config)
    return _SIM


def record_episode(
    seed: int, staging: Path, image_size: tuple[int, int], task: str = DEFAULT_TASK
) -> RecordedEpisode | _Failure:
    """Plan and replay one seed of ``task``, recording it; a failed replay returns a ``_Failure``."""
    import uuid  # noqa: PLC0415

    from acorn.expert import plan_episode  # noqa: PLC0415

    plan = plan_episode(seed, task=task)
    actions = plan.actions  # (T, 14)
    sim = _sim(image_size, len(actions), task)
    observation = sim.reset(seed)
    recorder = EpisodeRecorder(staging / f"seed_{seed}_{uuid.uuid4().hex[:8]}.mp4", seed=seed,
                               object_pose=observation.object_pose, image_size=image_size, fps=FPS)
    max_reward = 0
    try:
        for action in actions:
            result = sim.step(action)
            recorder.add(qpos=observation.qpos, qvel=observation.qvel,
                         ee_positions=observation.ee_positions, image=observation.image,
                         action=action, reward=result.reward, success=result.success)
            max_reward = max(max_reward, int(result.reward))
            observation = result.observation
            if result.done:
                break
    except BaseException:
        recorder.abort()
        raise
    episode = recorder.finish()
    if not episode.success:
        episode.video_file.unlink(missing_ok=True)
        return _Failure(seed, f"replay reached reward {max_reward}, not 4")
    return episode


# -- main side --------------------------------------------------------------------------------
def check_arguments(root: Path, *, episodes: int, seed: int, image_size: tuple[int, int], workers: int,
                    overwrite: bool) -> None:
    """Refuse bad arguments or an existing output folder before any work (or progress bar) starts."""
    _check(episodes, seed, image_size, workers)
    check_target(Path(root), overwrite=overwrite)


def _check(episodes: int, seed: int, image_size: tuple[int, int], workers: int) -> None:
    if episodes < 1:
        raise ConfigError(f"--episodes must be >= 1, got {episodes}")
    if seed < 0:
        raise ConfigError(f"--seed must be >= 0, got {seed}")
    height, width = image_size
    if not (2 <= height <= 4096 and 2 <= width <= 4096) or height % 2 or width % 2:
        raise ConfigError(f"--image-size must be two even sizes in [2, 4096] px (H.264 needs even "
                          f"sizes), got {height} {width}")
    if workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}")


def collect(root: Path, *, episodes: int, seed: int = 0, image_size: tuple[int, int] = IMAGE_SIZE,
            workers: int = 2, overwrite: bool = False, command: str | None = None,
            progress: Callable[[int, int], None] | None = None, task: str = DEFAULT_TASK) -> CollectReport:
    """Write ``episodes`` successful expert demonstrations of ``task`` to ``root``.

    Args:
        progress: called as ``progress(written, failed)`` after each attempt (e.g. a tqdm update).

    Raises:
        ConfigError: bad arguments. DatasetError: ``root`` exists (without ``overwrite``), or too
        many replays failed.
    """
    _check(episodes, seed, image_size, workers)
    if task not in TASK_NAMES:
        raise ConfigError(f"unknown task {task!r}; the tasks are {', '.join(TASK_NAMES)}")
    apply_defaults()  # MUJOCO_GL=egl etc., inherited by the spawned workers
    started = time.perf_counter()
    max_attempts = 2 * episodes + 5
    failed: list[int] = []
    writer = DatasetWriter(root, fps=FPS, image_size=image_size, command=command,
                           overwrite=overwrite,
                           extra={"generator": "scripted expert (acorn.expert.plan_episode), "
                                  "replayed in the joint-position sim, end_on_success=False",
                                  "first_seed": seed, "task": task})
    staging = writer.staging_dir()

    def handle(outcome: RecordedEpisode | _Failure) -> None:
        if isinstance(outcome, _Failure):
            failed.append(outcome.seed)
            writer.note_failed(outcome.seed, outcome.reason)
        elif writer.episode_count < episodes:
            writer.add(outcome)
        else:
            outcome.video_file.unlink(missing_ok=True)  # an extra in-flight episode
        if progress is not None:
            progress(writer.episode_count, len(failed))

    next_seed = seed
    if workers == 1:
        while writer.episode_count < episodes and next_seed - seed < max_attempts:
            handle(record_episode(next_seed, staging, image_size, task))
            next_seed += 1
    else:
        context = multiprocessing.get_context("spawn")  # a fresh EGL context per worker
        with concurrent.futures.ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            pending: dict[int, concurrent.futures.Future[RecordedEpisode | _Failure]] = {}
            try:
                while writer.episode_count < episodes:
                    # keep every worker busy, but never more episodes in flight than still needed
                    needed = episodes - writer.episode_count
                    while (len(pending) < min(workers, needed) and next_seed - seed < max_attempts):
                        pending[next_seed] = pool.submit(record_episode, next_seed, staging, image_size, task)
                        next_seed += 1
                    if not pending:
                        break
                    first = min(pending)  # results in seed order
                    handle(pending.pop(first).result())
            except BaseException:
                for future in pending.values():
                    future.cancel()
                raise
            for future in pending.values():  # finished extras: drop their videos
                outcome = future.result()
                if isinstance(outcome, RecordedEpisode):
                    outcome.video_file.unlink(missing_ok=True)
    if writer.episode_count < episodes:
        raise DatasetError(f"only {writer.episode_count} of {episodes} expert replays succeeded in "
                           f"{next_seed - seed} attempts (failed seeds: {failed}); the dataset in "
                           f"{root} was left incomplete")
    writer.close()
    size = sum(p.stat().st_size for p in Path(root).rglob("*") if p.is_file())
    return CollectReport(root=Path(root), episodes=writer.episode_count, frames=writer.frame_count,
                         attempts=next_seed - seed, failed_seeds=failed,
                         seconds=time.perf_counter() - started, bytes_on_disk=size)
