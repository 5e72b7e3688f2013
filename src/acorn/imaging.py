"""The one image conversion between the simulator's frames and a policy's input.

Training (dataset loader) and deployment (policy node, in-process rollout) both call
:func:`to_model_image`, so a policy sees the same pixels in both.
"""

from __future__ import annotations

import numpy as np

from acorn.errors import ConfigError


def to_model_image(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Convert an RGB frame to a policy input.

    Args:
        image: ``(H, W, 3)`` uint8 RGB frame.
        size: target ``(height, width)``; each must divide the frame's size exactly, since the
            frame is down-sampled by averaging ``H/h x W/w`` pixel blocks (an exact, cheap area
            filter with no interpolation library in the loop).

    Returns:
        ``(3, h, w)`` float32, channel-first, values in [0, 1] (LeRobot's image convention).
    """
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise ConfigError(
            f"expected an (H, W, 3) uint8 RGB image, got shape {image.shape} dtype {image.dtype}"
        )
    height, width = image.shape[:2]
    target_h, target_w = size
    if target_h <= 0 or target_w <= 0 or height % target_h or width % target_w:
        raise ConfigError(
            f"cannot down-sample a {height}x{width} image to {target_h}x{target_w}: the target "
            "must divide the source size exactly (e.g. 480x640 -> 240x320, 120x160, 96x128)"
        )
    factor_h, factor_w = height // target_h, width // target_w
    pixels = image.astype(np.float32)  # (H, W, 3)
    if factor_h > 1 or factor_w > 1:
        pixels = pixels.reshape(target_h, factor_h, target_w, factor_w, 3).mean(axis=(1, 3))
    return np.ascontiguousarray(pixels.transpose(2, 0, 1) / np.float32(255.0))  # (3, h, w)
