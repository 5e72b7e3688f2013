"""The sim stage with ``render`` thread or process (real time): each step's joint states at its
tick, its frame, the picture the tick would have rendered, after them with the same stamp (from
the sim's own outputs, or from the frame process's deliverer); the episode's end counts every
frame sent and the ones dropped."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from acorn import topics
from acorn.deploy.sim_stage import SimStage, SimStageConfig
from acorn.errors import ConfigError
from acorn.payloads import SimStep
from acorn.sim import JOINT_NAMES, AlohaSim, SimConfig
from acorn.sim.constants import DT_NS

SIM = SimConfig(image_height=48, image_width=64, max_steps=12)


class Outputs:
    def __init__(self) -> None:
        self.observations: list[tuple[int, SimStep, np.ndarray | None, np.ndarray]] = []
        self.frames: list[tuple[int, np.ndarray]] = []
        self.ends: list[dict[str, object]] = []

    def observation(self, stamp_ns: int, observation, step: SimStep) -> None:  # noqa: ANN001
        self.observations.append((stamp_ns, step, observation.image, observation.qpos.copy()))

    def resend(self) -> None:
        pass

    def episode_event(self, stamp_ns: int, values: dict[str, object]) -> None:
        if values.get("event") == "end":
            self.ends.append(values)

    def executed(self, stamp_ns: int, command: np.ndarray) -> None:
        pass

    def chunk_switch(self, stamp_ns: int, switch) -> None:  # noqa: ANN001
        pass

    def frame(self, stamp_ns: int, image: np.ndarray) -> None:
        self.frames.append((stamp_ns, image))


def _episode(render: str, seed: int = 4, *, paced: bool = True, frames_dir: Path | None = None) -> Outputs:
    """One episode; with render process, the child saves its frames in ``frames_dir`` and they are
    read back into ``outputs.frames``."""
    outputs = Outputs()
    deliverer = None if frames_dir is None else (lambda: ("acorn.sim.frame_process:save_frames",
                                                          {"directory": str(frames_dir)}))
    stage = SimStage(AlohaSim(SIM), SimStageConfig(mode="realtime", render=render), outputs,  # type: ignore[arg-type]
                     lambda level, text: None, frame_deliverer=deliverer)
    try:
        stage.reset(seed)
        start = outputs.observations[0]
        rng = np.random.default_rng(seed)
        points = [start[3] + rng.normal(0.0, 0.01, 14) * k for k in range(SIM.max_steps + 1)]
        for point in points:
            point[[6, 13]] = np.clip(point[[6, 13]], 0.0, 1.0)
        stage.trajectory(start[0], JOINT_NAMES, points, [k * DT_NS for k in range(len(points))])
        while stage.running:
            stage.control_tick()
            if render != "tick" and paced and stage.running:  # as a 50 Hz tick would: the frame is out before the next
                stage._frames.drain()  # type: ignore[union-attr]
    finally:
        stage.close()
    if frames_dir is not None:
        outputs.frames = sorted((int(path.stem), np.load(path)) for path in frames_dir.glob("*.npy"))
    return outputs


@pytest.mark.parametrize("render", ["thread", "process"])
def test_frames_rendered_off_the_tick_are_the_ticks_own_pictures_with_their_stamps(render: str, tmp_path: Path) -> None:
    inline = _episode("tick")
    threaded = _episode(render, frames_dir=tmp_path if render == "process" else None)
    assert [o[0] for o in threaded.observations] == [o[0] for o in inline.observations]
    assert all(step.image for _, step, _, _ in threaded.observations)  # every step announces its frame
    # the reset's frame goes with its observation (re-sent until the first plan); the steps' come after
    assert np.array_equal(threaded.observations[0][2], inline.observations[0][2])
    assert all(o[2] is None for o in threaded.observations[1:])
    rendered = {stamp: image for stamp, image in threaded.frames}
    assert sorted(rendered) == [o[0] for o in inline.observations[1:]]
    assert all(np.array_equal(rendered[stamp], image) for stamp, _, image, _ in inline.observations[1:])
    end = threaded.ends[-1]
    camera = f"{topics.SENT_KEY_PREFIX}{topics.CAMERA_IMAGE}"
    assert end[camera] == inline.ends[-1][camera] == SIM.max_steps + 1
    assert end["dropped_frames"] == 0 and "dropped_frames" not in inline.ends[-1]


@pytest.mark.parametrize("render", ["thread", "process"])
def test_rendering_off_the_tick_is_refused_in_lockstep_with_what_to_do(render: str) -> None:
    with pytest.raises(ConfigError, match=f"render {render} is for mode realtime.*set render tick"):
        SimStageConfig(mode="lockstep", render=render)  # type: ignore[arg-type]


def test_an_unknown_render_place_is_refused_with_the_choices() -> None:
    with pytest.raises(ConfigError, match="render must be one of tick, thread, process; got 'gpu'"):
        SimStageConfig(mode="realtime", render="gpu")  # type: ignore[arg-type]


def test_an_unknown_background_scheduler_is_refused_with_the_choices() -> None:
    with pytest.raises(ConfigError, match="background_scheduler must be one of normal, idle; got 'fifo'"):
        SimStageConfig(mode="realtime", render="process", background_scheduler="fifo")  # type: ignore[arg-type]


def test_render_process_without_a_deliverer_is_refused_before_anything_starts() -> None:
    with pytest.raises(ConfigError, match="render process needs a deliverer"):
        SimStage(AlohaSim(SIM), SimStageConfig(mode="realtime", render="process"), Outputs(), lambda level, text: None)


@pytest.mark.parametrize("render", ["thread", "process"])
def test_ticks_faster_than_frames_drop_frames_and_the_end_counts_each_sent_or_dropped(render: str, tmp_path: Path) -> None:
    # no pause between ticks: frames wait, and newer ones replace them
    outputs = _episode(render, paced=False, frames_dir=tmp_path if render == "process" else None)
    end = outputs.ends[-1]
    sent = end[f"{topics.SENT_KEY_PREFIX}{topics.CAMERA_IMAGE}"]
    assert sent == len(outputs.frames) + 1  # + the reset's
    assert end["dropped_frames"] == SIM.max_steps - len(outputs.frames)
    assert outputs.frames[-1][0] == outputs.observations[-1][0]  # the last step's frame is never dropped
