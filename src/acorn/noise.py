"""The paper's Gaussian action noise, one function for every path.

Scheme (paper, "Noise Resilience Evaluation"): at each control step the noise is *activated* with
probability ``p``; when activated, ``beta = eta * sigma`` with ``eta ~ N(0, 1)`` (one scalar for
the whole 14-D action) and the executed command is ``(1 + beta) * a``; otherwise ``a`` unchanged.

Determinism: the random numbers of a step are drawn from a generator seeded by
``(seed, step, NOISE_STREAM_ID)`` alone, so the ROS noise node, the in-process rollout and a
replay perturb step ``k`` of episode seed ``s`` identically whatever the timing or the order in
which steps are processed. The activation draw and ``eta`` are always both drawn, so ``eta`` of a
step does not depend on ``p``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from acorn.errors import ConfigError
from acorn.task import ACTION_DIM

# A fixed constant mixed into the seed so the noise stream never coincides with another
# component's stream seeded by the same (seed, step) (e.g. a sim or a policy sampler).
NOISE_STREAM_ID = 0x4E015E  # "NOISE"

# name -> (p, sigma), the paper's presets plus "none".
NOISE_PRESETS: dict[str, tuple[float, float]] = {
    "none": (0.0, 0.0),
    "light": (0.1, 0.04),
    "normal": (0.2, 0.06),
    "heavy": (0.3, 0.08),
}


@dataclass(frozen=True)
class NoiseSpec:
    """A noise level: activation probability ``p`` in [0, 1] and intensity ``sigma`` >= 0.

    ``name`` is a preset name or ``"custom"``; it is a label only, ``p`` and ``sigma`` rule.
    """

    name: str
    p: float
    sigma: float

    CUSTOM: ClassVar[str] = "custom"

    def __post_init__(self) -> None:
        if not isinstance(self.p, (int, float)) or not math.isfinite(self.p) or not 0.0 <= self.p <= 1.0:
            raise ConfigError(f"noise p must be a probability in [0, 1], got {self.p!r}")
        if not isinstance(self.sigma, (int, float)) or not math.isfinite(self.sigma) or self.sigma < 0.0:
            raise ConfigError(f"noise sigma must be a finite number >= 0, got {self.sigma!r}")
        if not self.name:
            raise ConfigError("noise spec needs a name (a preset name or 'custom')")

    @classmethod
    def parse(cls, name: str) -> NoiseSpec:
        """The preset called ``name`` (case-insensitive): none, light, normal or heavy."""
        key = name.strip().lower()
        if key not in NOISE_PRESETS:
            raise ConfigError(
                f"unknown noise preset {name!r}; choose one of: {', '.join(NOISE_PRESETS)} "
                "(or give p and sigma for a custom level)"
            )
        p, sigma = NOISE_PRESETS[key]
        return cls(key, p, sigma)

    @classmethod
    def from_text(cls, text: str) -> NoiseSpec:
        """A preset name (``normal``) or a custom level ``p=0.25,sigma=0.05`` (keys in either order).

        This is how ``acorn run --noise`` and the launch file's ``noise`` argument name a level.
        """
        if "=" not in text:
            return cls.parse(text)
        values: dict[str, float] = {}
        for part in text.split(","):
            key, _, value = part.partition("=")
            key = key.strip().lower()
            if key not in ("p", "sigma") or key in values:
                raise ConfigError(f"noise {text!r}: give a preset ({', '.join(NOISE_PRESETS)}) or 'p=P,sigma=S'")
            try:
                values[key] = float(value)
            except ValueError:
                raise ConfigError(f"noise {text!r}: {key}={value.strip()!r} is not a number") from None
        if set(values) != {"p", "sigma"}:
            raise ConfigError(f"noise {text!r}: a custom level needs both p and sigma ('p=P,sigma=S')")
        return cls.custom(values["p"], values["sigma"])

    @property
    def label(self) -> str:
        """The level's name in bag names, metadata and report rows: the preset, or ``custom-p<p>-s<sigma>``."""
        return f"{self.CUSTOM}-p{self.p:g}-s{self.sigma:g}" if self.name == self.CUSTOM else self.name

    @classmethod
    def custom(cls, p: float, sigma: float) -> NoiseSpec:
        """A custom level with the given activation probability and intensity."""
        return cls(cls.CUSTOM, float(p), float(sigma))

    @property
    def is_none(self) -> bool:
        """True when the spec never changes an action (p = 0 or sigma = 0)."""
        return self.p == 0.0 or self.sigma == 0.0


@dataclass(frozen=True)
class NoiseEvent:
    """What the noise did at one step: whether it fired and the scale offset ``beta``.

    ``beta`` is 0.0 when not activated; the executed command is ``(1 + beta) * action``.
    """

    activated: bool
    beta: float


def step_generator(seed: int, step: int) -> np.random.Generator:
    """The generator of one step's noise draws, a function of ``(seed, step)`` only."""
    if seed < 0 or step < 0:
        raise ConfigError(f"noise seed and step must be >= 0, got seed={seed}, step={step}")
    return np.random.default_rng([int(seed), int(step), NOISE_STREAM_ID])


def draw_event(spec: NoiseSpec, *, seed: int, step: int) -> NoiseEvent:
    """The noise event of step ``step`` of the episode seeded ``seed`` (no action needed)."""
    rng = step_generator(seed, step)
    uniform = float(rng.random())  # activation draw
    eta = float(rng.standard_normal())  # eta ~ N(0, 1), drawn whether or not activated
    activated = uniform < spec.p
    return NoiseEvent(activated=activated, beta=eta * spec.sigma if activated else 0.0)


def perturb(
    action: np.ndarray, spec: NoiseSpec, *, seed: int, step: int
) -> tuple[np.ndarray, NoiseEvent]:
    """Apply the paper's noise to one 14-D action.

    Args:
        action: ``(14,)`` joint-position command (radians; grippers normalised).
        spec: the noise level.
        seed: the episode's seed (>= 0).
        step: the control step within the episode (>= 0).

    Returns:
        ``(noised (14,) float64, event)``; ``noised`` is a new array, ``action`` is not modified.
    """
    values = np.asarray(action, dtype=np.float64)
    if values.shape != (ACTION_DIM,):
        raise ConfigError(f"expected a ({ACTION_DIM},) action, got shape {values.shape}")
    event = draw_event(spec, seed=seed, step=step)
    noised = (1.0 + event.beta) * values if event.activated else values.copy()
    return noised, event


def perturb_points(
    points: np.ndarray, spec: NoiseSpec, *, seed: int, first_step: int
) -> tuple[np.ndarray, list[NoiseEvent]]:
    """:func:`perturb` applied to each point of a plan: row ``k`` is the action of step
    ``first_step + k`` and gets exactly that step's noise, so a step is perturbed the same
    whether its action came alone (lockstep) or inside a streamed trajectory (real time).

    Args:
        points: ``(k, 14)`` actions for steps ``first_step ... first_step + k - 1``.

    Returns:
        ``(noised (k, 14) float64, one NoiseEvent per row)``.
    """
    rows = np.asarray(points, dtype=np.float64)
    if rows.ndim != 2:
        raise ConfigError(f"expected (k, {ACTION_DIM}) points, got shape {rows.shape}")
    results = [perturb(row, spec, seed=seed, step=first_step + k) for k, row in enumerate(rows)]
    noised = np.stack([values for values, _event in results]) if results else rows.copy()
    return noised, [event for _values, event in results]
