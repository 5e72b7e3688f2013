"""Small synthetic datasets written through the real writer, for tests and demos without a sim.

Episode ``e`` step ``t`` has ``action = e * 100 + t`` in every dimension, ``qpos = action + 0.5``,
``qvel = -action``, ``ee_positions = action * 0.01`` and reward ``min(t, 4)``; the last step is
the success. Frames are smooth gradients with a moving square (video-friendly).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from acorn.data.writer import DatasetWriter

IMAGE_SIZE = (48, 64)


def synthetic_frame(seed: int, t: int, size: tuple[int, int] = IMAGE_SIZE) -> np.ndarray:
    """``(H, W, 3)`` uint8 frame of episode seed ``seed`` at step ``t``."""
    height, width = size
    yy, xx = np.mgrid[0:height, 0:width]
    frame = np.zeros((height, width, 3), np.uint8)
    frame[..., 0] = (xx * 255 // width).astype(np.uint8)
    frame[..., 1] = (yy * 255 // height).astype(np.uint8)
    frame[..., 2] = 40 + (seed * 13) % 100
    top = (t * 2) % (height - 8)
    frame[top:top + 8, 8:16] = (220, 220, 40)
    return frame


def write_synthetic_dataset(root: Path, lengths: Sequence[int], *, overwrite: bool = False,
                            seed0: int = 0, image_size: tuple[int, int] = IMAGE_SIZE) -> Path:
    """Write ``len(lengths)`` episodes (seeds ``seed0, seed0+1, ...``) plus one noted failure."""
    with DatasetWriter(root, fps=50, image_size=image_size, command="synthetic",
                       overwrite=overwrite) as writer:
        for episode, length in enumerate(lengths):
            seed = seed0 + episode
            recorder = writer.recorder(seed=seed, object_pose=np.arange(7) * 0.1 + episode)
            for t in range(length):
                value = episode * 100 + t
                recorder.add(qpos=np.full(14, value + 0.5), qvel=np.full(14, -value),
                             ee_positions=np.full(6, value * 0.01),
                             image=synthetic_frame(seed, t, image_size),
                             action=np.full(14, float(value)), reward=min(t, 4),
                             success=t == length - 1)
            writer.add(recorder.finish())
        writer.note_failed(seed0 + len(lengths), "synthetic failure")
    return root
