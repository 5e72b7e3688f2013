"""The recorder benchmark's numbers are measured, consistent and within the episode budget."""

from __future__ import annotations

import pytest

from acorn.bag.throughput import format_table, measure_recorder
from acorn.errors import ConfigError


def test_raw_images_keep_a_400_step_episode_under_60_mb() -> None:
    result = measure_recorder("raw", steps=400)
    assert result.messages > 400 * 10
    assert result.mb_per_episode <= 60.0


def test_every_nth_frame_records_fewer_bytes_than_every_frame() -> None:
    every, nth = measure_recorder("raw", steps=50), measure_recorder("every_nth:5", steps=50)
    assert nth.bag_bytes < every.bag_bytes and nth.messages == every.messages - 40
    assert nth.live_mb_per_s == pytest.approx(every.live_mb_per_s)


def test_table_has_one_row_per_measurement() -> None:
    table = format_table([measure_recorder("off", steps=20), measure_recorder("compressed", steps=20)])
    assert table.splitlines()[1].startswith("off") and table.splitlines()[2].startswith("compressed")


def test_unknown_image_option_is_refused_listing_the_choices() -> None:
    with pytest.raises(ConfigError, match="raw, compressed, png, every_nth:5, off"):
        measure_recorder("gif", steps=5)
