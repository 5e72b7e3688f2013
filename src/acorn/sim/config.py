"""Configuration of one simulated ALOHA environment."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final, Literal, get_args

from acorn.errors import ConfigError
from acorn.task import DEFAULT_TASK, EPISODE_STEPS, IMAGE_HEIGHT, IMAGE_WIDTH, TASK_NAMES

RenderQuality = Literal["fast", "original"]
RENDER_QUALITIES: Final[tuple[str, ...]] = get_args(RenderQuality)
#: Largest accepted image side [px]; bigger frames would not fit the EGL offscreen buffer
#: budget on the CPU renderer (and no policy here wants them).
MAX_IMAGE_SIDE: Final[int] = 4096


@dataclass(frozen=True)
class SimConfig:
    """What an episode looks like.

    Attributes:
        task: which ALOHA task (``acorn.task.TASK_NAMES``): ``"transfer_cube"`` or ``"insertion"``.
        image_height: top-camera frame height [px].
        image_width: top-camera frame width [px].
        max_steps: control steps (of ``DT`` = 0.02 s) after which an episode is done.
        end_on_success: end the episode at the first step whose reward is 4.
        render_quality: ``"fast"`` (no shadows, reflections or multisampling; the default) or
            ``"original"`` (the model's own visual settings, as gym-aloha renders).
        render_images: render the top camera into observations; False leaves
            ``Observation.image`` as None (state-only use such as the expert replay).
        image_period: render only observations whose episode step is a multiple of this (1:
            every step). A policy that executes chunks of n actions looks at one frame in n,
            and rendering is most of a step's cost on the CPU, so the lockstep stack renders
            those frames only (the reset observation, step 0, always has one).
    """

    task: str = DEFAULT_TASK
    image_height: int = IMAGE_HEIGHT
    image_width: int = IMAGE_WIDTH
    max_steps: int = EPISODE_STEPS
    end_on_success: bool = True
    render_quality: RenderQuality = "fast"
    render_images: bool = True
    image_period: int = 1

    def __post_init__(self) -> None:
        if self.task not in TASK_NAMES:
            raise ConfigError(f"SimConfig.task must be one of {', '.join(TASK_NAMES)}; got {self.task!r}")
        for name in ("image_height", "image_width"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(f"SimConfig.{name} must be an int [px], got {value!r}")
            if not 1 <= value <= MAX_IMAGE_SIDE:
                raise ConfigError(f"SimConfig.{name} must be in [1, {MAX_IMAGE_SIDE}] px, got {value}")
        if isinstance(self.max_steps, bool) or not isinstance(self.max_steps, int) or self.max_steps < 1:
            raise ConfigError(f"SimConfig.max_steps must be a positive int, got {self.max_steps!r}")
        if isinstance(self.image_period, bool) or not isinstance(self.image_period, int) or self.image_period < 1:
            raise ConfigError(f"SimConfig.image_period must be a positive int [steps], got {self.image_period!r}")
        for name in ("end_on_success", "render_images"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(f"SimConfig.{name} must be a bool, got {getattr(self, name)!r}")
        if self.render_quality not in RENDER_QUALITIES:
            raise ConfigError(
                f"SimConfig.render_quality must be one of {', '.join(RENDER_QUALITIES)}; "
                f"got {self.render_quality!r}"
            )
