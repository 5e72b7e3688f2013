"""The user-space delay line holds each item for its delay, in order."""

from __future__ import annotations

import time

import pytest

from acorn.robot.delay_line import DelayLine


def test_items_come_out_after_the_delay_in_push_order() -> None:
    line = DelayLine(0.05)
    out: list[tuple[int, float]] = []
    start = time.monotonic()
    for index in range(5):
        line.push(lambda index=index: out.append((index, time.monotonic() - start)))
        time.sleep(0.01)
    deadline = time.monotonic() + 2.0
    while len(out) < 5 and time.monotonic() < deadline:
        time.sleep(0.01)
    line.close()
    assert [index for index, _ in out] == [0, 1, 2, 3, 4]
    assert all(held >= 0.05 for held in line.holds_s) and len(line.holds_s) == 5
    assert out[0][1] >= 0.05


def test_a_negative_delay_is_refused() -> None:
    with pytest.raises(ValueError, match="a delay must be >= 0 s"):
        DelayLine(-1.0)
