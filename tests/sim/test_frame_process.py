"""Frames rendered and delivered by a process of their own (acorn.sim.frame_process.FrameProcess):
the same pictures as the sim's own renderer, every submitted frame accounted for, and a child
that fails or dies reported by the parent's next call, with what happened."""

from __future__ import annotations

import os
import shutil
import signal
from pathlib import Path

import numpy as np
import pytest
from sim_steps import random_steps, submit_each_step

from acorn.errors import SimError
from acorn.sim import AlohaSim, SimConfig
from acorn.sim.frame_process import FrameProcess

CONFIG = SimConfig(image_height=48, image_width=64)
SAVE = "acorn.sim.frame_process:save_frames"


def test_a_frame_process_renders_and_delivers_the_same_pictures_as_the_sim(tmp_path: Path) -> None:
    sim = AlohaSim(CONFIG)
    delivered: list[int] = []
    with FrameProcess(CONFIG, SAVE, {"directory": str(tmp_path)}, delivered=delivered.append) as frames:
        assert frames.pid != os.getpid()
        expected = submit_each_step(sim, frames)
        assert delivered == list(range(25))  # the parent hears of each frame the child sent, in order
        assert frames.take_dropped() == 0
    assert all(np.array_equal(np.load(tmp_path / f"{key}.npy"), image) for key, image in expected.items())
    sim.close()


def test_states_that_waited_while_the_child_was_busy_are_dropped_but_the_newest(tmp_path: Path) -> None:
    sim = AlohaSim(SimConfig(image_height=48, image_width=64, render_images=False))
    delivered: list[int] = []
    with FrameProcess(CONFIG, SAVE, {"directory": str(tmp_path)}, delivered=delivered.append) as frames:
        os.kill(frames.pid, signal.SIGSTOP)  # the child busy: five states wait
        try:
            for index, _ in enumerate(random_steps(sim, 5)):
                frames.submit(index, sim.frame_state())
        finally:
            os.kill(frames.pid, signal.SIGCONT)
        frames.drain()
        assert delivered == [4] and frames.take_dropped() == 4
        assert frames.take_dropped() == 0  # each call counts since the last
    assert [path.stem for path in tmp_path.glob("*.npy")] == ["4"]


def test_a_deliverer_that_cannot_be_made_fails_the_start_with_its_reason(tmp_path: Path) -> None:
    (tmp_path / "a-file").write_text("")
    with pytest.raises(SimError, match="the frame process .* failed: FileExistsError"):
        FrameProcess(CONFIG, SAVE, {"directory": str(tmp_path / "a-file")})
    with pytest.raises(SimError, match="a deliverer is named 'module:function', got 'save_frames'"):
        FrameProcess(CONFIG, "save_frames")


def test_a_delivery_that_fails_is_reported_by_the_next_call_with_the_childs_error(tmp_path: Path) -> None:
    sim = AlohaSim(SimConfig(image_height=48, image_width=64, render_images=False))
    sim.reset(0)
    out = tmp_path / "frames"
    frames = FrameProcess(CONFIG, SAVE, {"directory": str(out)})
    try:
        shutil.rmtree(out)  # np.save finds no folder
        frames.submit(0, sim.frame_state())
        with pytest.raises(SimError, match="the frame process .* (failed: FileNotFoundError|exited with status 1)"):
            frames.drain()
    finally:
        frames.close()


def test_a_killed_frame_process_is_reported_with_its_exit_status(tmp_path: Path) -> None:
    sim = AlohaSim(SimConfig(image_height=48, image_width=64, render_images=False))
    sim.reset(0)
    frames = FrameProcess(CONFIG, SAVE, {"directory": str(tmp_path)})
    try:
        os.kill(frames.pid, signal.SIGKILL)
        with pytest.raises(SimError, match=r"the frame process \(pid \d+\) exited with status -9"):
            frames.render(sim.frame_state())
    finally:
        frames.close()


def test_the_child_runs_at_the_nice_value_it_is_given_without_privilege(tmp_path: Path) -> None:
    with FrameProcess(CONFIG, SAVE, {"directory": str(tmp_path)}, nice=9) as frames:
        fields = Path(f"/proc/{frames.pid}/stat").read_text().rsplit(")", 1)[1].split()
        assert int(fields[16]) == 9  # stat's 19th field, nice
    assert os.getpriority(os.PRIO_PROCESS, 0) == 0  # the parent's is its own


def test_the_child_runs_under_sched_idle_when_told_so_without_privilege(tmp_path: Path) -> None:
    """The sim's background_scheduler idle: a SCHED_IDLE child never preempts the sim's tick when it wakes."""
    with FrameProcess(CONFIG, SAVE, {"directory": str(tmp_path)}, nice=19, idle=True) as frames:
        fields = Path(f"/proc/{frames.pid}/stat").read_text().rsplit(")", 1)[1].split()
        assert int(fields[38]) == os.SCHED_IDLE  # stat's 41st field, policy
        assert int(fields[16]) == 19
        sim = AlohaSim(CONFIG)
        sim.reset(seed=0)
        frames.submit(1, sim.frame_state())
        frames.drain()
    assert (tmp_path / "1.npy").is_file()  # it still renders
    assert os.sched_getscheduler(0) == os.SCHED_OTHER  # the parent keeps its own
