"""Camera images in bags: compressing frames for the recorder, decoding them for readers.

The recorder (:mod:`acorn.deploy.recording`) picks the mode (raw, compressed, every n-th, off);
this module supplies its compressor and the decoders.

Measured on gym-aloha's 480x640 rgb8 transfer-cube frames (``acorn bench monitor`` repeats it):

======================  =============  ===============  ==========================
option                  bytes / frame  encode [ms]      400-step episode
======================  =============  ===============  ==========================
raw, zstd chunks        ~25-30 kB      ~1 (zstd)        ~10-12 MB, lossless
png (level 1)           ~30 kB         ~8               ~12 MB, lossless
jpeg (quality 90)       ~20 kB         ~1.6             ~8 MB, lossy
raw, no compression     922 kB         0                370 MB
======================  =============  ===============  ==========================

Rendered frames are mostly flat colours, so zstd chunk compression alone keeps raw frames
small; **raw, every frame** is our recommended default (lossless, replayable as
``sensor_msgs/Image`` for a live policy, ~1 ms/frame of zstd). Real or noisy cameras compress
far worse: choose ``compressed`` (JPEG) or every n-th frame there. Compressed frames go to
``<image topic>/compressed`` as ``sensor_msgs/CompressedImage`` with image_transport's format string
(``"rgb8; jpeg compressed bgr8"``: what OpenCV's ``imdecode`` hands back).
"""

from __future__ import annotations

import io
from collections.abc import Callable
from typing import Any, Literal

import numpy as np

from acorn.bag import messages
from acorn.bag.schemas import jazzy_typestore
from acorn.errors import BagError, ConfigError

RAW_TYPE = "sensor_msgs/msg/Image"
COMPRESSED_TYPE = "sensor_msgs/msg/CompressedImage"


def _pil() -> Any:
    try:
        from PIL import Image  # Pillow comes with matplotlib, a requirement of the stack
    except ImportError:  # pragma: no cover - only without matplotlib
        raise BagError("PNG/JPEG image recording needs Pillow: pip install pillow") from None
    return Image


def image_array(message: Any) -> np.ndarray:
    """Pixels (H, W, 3) uint8 RGB of a decoded ``sensor_msgs/Image`` (rgb8 or bgr8)."""
    if message.encoding not in ("rgb8", "bgr8"):
        raise BagError(f"image encoding {message.encoding!r} is not supported; use rgb8 or bgr8")
    data = np.frombuffer(bytes(message.data), dtype=np.uint8)
    rows = data.reshape(message.height, message.step)[:, : message.width * 3]
    pixels = rows.reshape(message.height, message.width, 3)  # (H, W, 3)
    return pixels[..., ::-1].copy() if message.encoding == "bgr8" else pixels.copy()


def encode(pixels: np.ndarray, fmt: Literal["png", "jpeg"], *, quality: int = 90, level: int = 1) -> bytes:
    """PNG (zlib ``level`` 0-9) or JPEG (``quality`` 1-95) bytes of (H, W, 3) uint8 RGB."""
    image = _pil().fromarray(np.ascontiguousarray(pixels, dtype=np.uint8), mode="RGB")
    buffer = io.BytesIO()
    if fmt == "png":
        image.save(buffer, "PNG", compress_level=level)
    elif fmt == "jpeg":
        image.save(buffer, "JPEG", quality=quality)
    else:
        raise ConfigError(f"unknown image format {fmt!r}; choose png or jpeg")
    return buffer.getvalue()


def decode_compressed(message: Any) -> np.ndarray:
    """Pixels (H, W, 3) uint8 RGB of a decoded ``sensor_msgs/CompressedImage`` (PNG or JPEG)."""
    with _pil().open(io.BytesIO(bytes(message.data))) as image:
        return np.asarray(image.convert("RGB")).copy()


def compress_image_cdr(
    cdr: bytes | memoryview, fmt: Literal["png", "jpeg"], *, quality: int = 90, level: int = 1
) -> bytes:
    """``sensor_msgs/CompressedImage`` CDR from ``sensor_msgs/Image`` CDR, same header.

    Args:
        cdr: a raw Image message as an rclpy raw subscription hands it over.
        fmt: ``"png"`` (lossless) or ``"jpeg"``.
    """
    raw = messages.deserialize(cdr, RAW_TYPE)
    data = encode(image_array(raw), fmt, quality=quality, level=level)
    types = jazzy_typestore().types
    compressed = types[COMPRESSED_TYPE](
        header=raw.header,
        format=f"rgb8; {fmt} compressed bgr8",
        data=np.frombuffer(data, dtype=np.uint8),
    )
    return messages.serialize(compressed, COMPRESSED_TYPE)


def make_compressor(
    fmt: Literal["png", "jpeg"] = "jpeg", *, quality: int = 90, level: int = 1
) -> Callable[[bytes], bytes]:
    """A ``(Image CDR) -> (CompressedImage CDR)`` function for the recorder's ``compressed`` mode.

    JPEG quality 90 is the default: ~1.6 ms per 480x640 frame, well inside a 20 ms step; PNG
    (lossless) costs ~8 ms at level 1.
    """
    if fmt not in ("png", "jpeg"):
        raise ConfigError(f"unknown image format {fmt!r}; choose png or jpeg")
    if not 1 <= quality <= 95:
        raise ConfigError(f"jpeg quality must be in 1..95, got {quality}")
    if not 0 <= level <= 9:
        raise ConfigError(f"png level must be in 0..9, got {level}")

    def compress(cdr: bytes) -> bytes:
        return compress_image_cdr(cdr, fmt, quality=quality, level=level)

    return compress
