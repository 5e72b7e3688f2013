"""Frames rendered on a thread of their own (acorn.sim.frames.FrameThread): the same pictures as
the sim's own renderer, newer states replacing one that waits, failures surfacing where asked."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from sim_steps import submit_each_step

from acorn.errors import SimError
from acorn.sim import AlohaSim, SimConfig
from acorn.sim.frames import FrameThread

CONFIG = SimConfig(image_height=48, image_width=64)


def test_a_frame_thread_renders_the_same_pictures_as_the_sim_for_every_step() -> None:
    sim = AlohaSim(CONFIG)
    delivered: dict[int, np.ndarray] = {}
    frames = FrameThread(sim.model, CONFIG, delivered.__setitem__)
    try:
        expected = submit_each_step(sim, frames)
        assert sorted(delivered) == list(range(25))
        assert all(np.array_equal(delivered[key], expected[key]) for key in expected)
        assert frames.take_dropped() == 0
    finally:
        frames.close()
        sim.close()


def test_a_newer_state_replaces_the_one_waiting_and_is_counted_as_dropped() -> None:
    sim = AlohaSim(SimConfig(image_height=48, image_width=64, render_images=False))
    sim.reset(0)
    busy, release = threading.Event(), threading.Event()
    delivered: list[object] = []

    def deliver(key: object, frame: np.ndarray) -> None:
        delivered.append(key)
        busy.set()
        assert release.wait(10)

    frames = FrameThread(sim.model, CONFIG, deliver)
    try:
        frames.submit("first", sim.frame_state())
        assert busy.wait(10)  # the first is being delivered: the next ones wait
        frames.submit("second", sim.frame_state())
        frames.submit("third", sim.frame_state())
        release.set()
        frames.drain()
        assert delivered == ["first", "third"]
        assert frames.take_dropped() == 1 and frames.take_dropped() == 0
    finally:
        release.set()
        frames.close()


def test_a_failure_on_the_frame_thread_is_raised_by_the_next_call_with_its_cause() -> None:
    sim = AlohaSim(SimConfig(image_height=48, image_width=64, render_images=False))
    sim.reset(0)

    def deliver(key: object, frame: np.ndarray) -> None:
        raise RuntimeError("the publisher is gone")

    frames = FrameThread(sim.model, CONFIG, deliver)
    try:
        frames.submit(1, sim.frame_state())
        with pytest.raises(SimError, match="frame thread failed: the publisher is gone"):
            frames.drain()
        with pytest.raises(SimError, match="the publisher is gone"):
            frames.submit(2, sim.frame_state())
    finally:
        frames.close()


def test_the_setup_runs_on_the_frame_thread_before_it_renders() -> None:
    sim = AlohaSim(SimConfig(image_height=48, image_width=64, render_images=False))
    sim.reset(0)
    order: list[tuple[str, int]] = []
    frames: FrameThread[int] = FrameThread(sim.model, CONFIG, lambda key, frame: order.append(("frame", threading.get_native_id())),
                         setup=lambda: order.append(("setup", threading.get_native_id())))
    try:
        frames.submit(0, sim.frame_state())
        frames.drain()
    finally:
        frames.close()
    assert [what for what, _ in order] == ["setup", "frame"]
    assert order[0][1] == order[1][1] != threading.get_native_id()
