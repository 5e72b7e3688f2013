"""Control steps per second of the sim core (one top-camera render per step) vs gym-aloha's env.

Both loops run the same number of steps with the same commands (small offsets around the start
pose) at the same resolution, in this one process, one after the other. gym-aloha's loop is its
own ``gym.make("gym_aloha/AlohaTransferCube-v0").step``, which renders what its task's
observation holds (three 480x640 cameras, the model's full visual settings) through dm_control.
Resets (and GL context creation) are outside the timed loops.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass

import numpy as np

from acorn.errors import ConfigError
from acorn.task import IMAGE_SIZE

#: Target speed-up of the core over gym-aloha's env.step (issue "Foundation", Benchmark).
TARGET_RATIO = 10.0


@dataclass(frozen=True)
class Timing:
    """One timed loop."""

    name: str
    steps: int
    seconds: float

    @property
    def steps_per_second(self) -> float:
        return self.steps / self.seconds

    @property
    def ms_per_step(self) -> float:
        return 1000.0 * self.seconds / self.steps


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--steps", type=int, default=50, help="control steps per loop (default 50)")
    parser.add_argument("--seed", type=int, default=0, help="episode seed (default 0)")
    parser.add_argument(
        "--image-size", type=int, nargs=2, default=IMAGE_SIZE, metavar=("H", "W"), help="camera frame size [px]"
    )
    parser.add_argument("--skip-gym-aloha", action="store_true", help="time only the core (no ratio)")


def _commands(start: np.ndarray, steps: int, seed: int) -> np.ndarray:
    """``(steps, 14)`` commands: the start pose plus small smooth offsets [rad]."""
    rng = np.random.default_rng(seed)
    offsets = np.cumsum(rng.normal(0.0, 0.005, size=(steps, start.shape[0])), axis=0)  # (steps, 14)
    return start + np.clip(offsets, -0.2, 0.2)


def time_core(commands: np.ndarray, seed: int, height: int, width: int, *, render: bool, quality: str) -> Timing:
    """Time ``AlohaSim.step`` over ``commands`` (one render per step when ``render``)."""
    from acorn.sim import AlohaSim, SimConfig

    config = SimConfig(
        image_height=height,
        image_width=width,
        max_steps=len(commands) + 1,
        end_on_success=False,
        render_quality=quality,  # type: ignore[arg-type]
        render_images=render,
    )
    with AlohaSim(config) as sim:
        sim.reset(seed)
        start = time.perf_counter()
        for command in commands:
            sim.step(command)
        seconds = time.perf_counter() - start
    label = f"acorn core, {quality} render" if render else "acorn core, no render"
    return Timing(label, len(commands), seconds)


def time_gym_aloha(commands: np.ndarray, seed: int, height: int, width: int) -> Timing:
    """Time gym-aloha's own ``env.step`` loop over ``commands``."""
    import gym_aloha  # noqa: F401  (registers the gym_aloha/ environments)
    import gymnasium as gym

    env = gym.make(
        "gym_aloha/AlohaTransferCube-v0", observation_height=height, observation_width=width
    )
    try:
        env.reset(seed=seed)
        start = time.perf_counter()
        for command in commands:
            env.step(command)
        seconds = time.perf_counter() - start
    finally:
        env.close()
    return Timing("gym-aloha env.step", len(commands), seconds)


def format_table(timings: list[Timing], reference: Timing | None) -> str:
    lines = [f"{'loop':<28} {'steps':>6} {'seconds':>8} {'ms/step':>8} {'steps/s':>8} {'vs gym-aloha':>13}"]
    for timing in timings:
        ratio = f"{timing.steps_per_second / reference.steps_per_second:12.1f}x" if reference else f"{'-':>13}"
        lines.append(
            f"{timing.name:<28} {timing.steps:>6d} {timing.seconds:>8.2f} {timing.ms_per_step:>8.2f} "
            f"{timing.steps_per_second:>8.1f} {ratio}"
        )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    if args.steps < 1:
        raise ConfigError(f"--steps must be a positive number of control steps, got {args.steps}")
    height, width = args.image_size
    from acorn.sim import START_ARM_POSE, SimConfig, sample_cube_pose

    SimConfig(image_height=height, image_width=width)  # validates the size with a clear error
    sample_cube_pose(args.seed)  # validates the seed
    start = np.concatenate([START_ARM_POSE[:6], [0.5], START_ARM_POSE[8:14], [0.5]])  # (14,)
    commands = _commands(start, args.steps, args.seed)  # (steps, 14)

    timings = [
        time_core(commands, args.seed, height, width, render=True, quality="fast"),
        time_core(commands, args.seed, height, width, render=True, quality="original"),
        time_core(commands, args.seed, height, width, render=False, quality="fast"),
    ]
    reference = None if args.skip_gym_aloha else time_gym_aloha(commands, args.seed, height, width)
    print(f"sim benchmark: {args.steps} control steps per loop, {height}x{width} frames, seed {args.seed}")
    print(format_table(timings + ([reference] if reference else []), reference))
    if reference is not None:
        ratio = timings[0].steps_per_second / reference.steps_per_second
        verdict = "meets" if ratio >= TARGET_RATIO else "misses"
        print(f"core (fast render) / gym-aloha env.step = {ratio:.1f}x ({verdict} the {TARGET_RATIO:.0f}x target)")
    return 0
