"""Image compression for the recorder and decoding for readers."""

from __future__ import annotations

import numpy as np
import pytest

from acorn.bag import messages
from acorn.bag.images import COMPRESSED_TYPE, decode_compressed, image_array, make_compressor
from acorn.bag.synthetic import sim_like_frame
from acorn.errors import ConfigError


@pytest.fixture
def frame() -> np.ndarray:
    return sim_like_frame(seed=1)


def test_png_compression_is_lossless_and_keeps_the_header(frame: np.ndarray) -> None:
    cdr = make_compressor("png")(messages.image(1_234_567_890, frame))
    compressed = messages.deserialize(cdr, COMPRESSED_TYPE)
    assert compressed.format == "rgb8; png compressed bgr8"
    assert messages.time_ns_of(compressed.header.stamp) == 1_234_567_890
    np.testing.assert_array_equal(decode_compressed(compressed), frame)


def test_jpeg_compression_is_close_and_much_smaller_than_raw(frame: np.ndarray) -> None:
    raw = messages.image(0, frame)
    cdr = make_compressor("jpeg", quality=90)(raw)
    decoded = decode_compressed(messages.deserialize(cdr, COMPRESSED_TYPE))
    assert len(cdr) < len(raw) / 10
    assert np.abs(decoded.astype(int) - frame.astype(int)).mean() < 3.0


def test_raw_image_message_round_trips_to_the_same_pixels(frame: np.ndarray) -> None:
    decoded = messages.deserialize(messages.image(0, frame), "sensor_msgs/msg/Image")
    np.testing.assert_array_equal(image_array(decoded), frame)


def test_unknown_compression_format_is_refused() -> None:
    with pytest.raises(ConfigError, match="choose png or jpeg"):
        make_compressor("webp")  # type: ignore[arg-type]
