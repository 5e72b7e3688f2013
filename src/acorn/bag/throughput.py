"""How fast the recorder writes compared with the live data rate, and how big an episode is.

``acorn bench monitor`` prints :func:`measure_recorder` for each image option. The messages of a
synthetic episode (every recorded topic, :mod:`acorn.bag.synthetic`) are serialised first, as
DDS hands them to the monitor already serialised; the timed part is exactly the recorder's work:
image compression where chosen, ``BagWriter.write`` (chunking, zstd) and ``close``.
"""

from __future__ import annotations

import re
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from acorn import topics
from acorn.bag.episodes import RECORDED_TOPICS
from acorn.bag.images import COMPRESSED_TYPE, make_compressor
from acorn.bag.synthetic import episode_messages, make_episode, sim_like_frame
from acorn.bag.writer import BagWriter
from acorn.errors import ConfigError
from acorn.sim.constants import DT_NS
from acorn.task import EPISODE_STEPS

#: The image options measured by default: ``raw``, ``compressed`` (JPEG q90), ``png``,
#: ``every_nth:N`` (raw, every N-th frame), ``off``.
IMAGE_OPTIONS: tuple[str, ...] = ("raw", "compressed", "png", "every_nth:5", "off")


@dataclass(frozen=True)
class RecorderThroughput:
    """One measured episode.

    Attributes:
        image_option: as in :data:`IMAGE_OPTIONS`.
        steps: control steps written (50 Hz).
        messages: messages written.
        input_bytes: CDR bytes arriving from the live topics (before image compression).
        bag_bytes: size of the finished bag on disk (MCAP + metadata.yaml).
        record_s: wall time spent recording (compression, writes, close) [s].
    """

    image_option: str
    steps: int
    messages: int
    input_bytes: int
    bag_bytes: int
    record_s: float

    @property
    def episode_s(self) -> float:
        """Sim time the episode covers [s]."""
        return self.steps * DT_NS / 1e9

    @property
    def live_mb_per_s(self) -> float:
        """The live data rate the recorder must keep up with [MB/s]."""
        return self.input_bytes / self.episode_s / 1e6

    @property
    def record_mb_per_s(self) -> float:
        """What the recorder sustains on this machine [MB/s of live data]."""
        return self.input_bytes / self.record_s / 1e6

    @property
    def realtime_factor(self) -> float:
        """Episode time / recording time: > 1 keeps up with 50 Hz."""
        return self.episode_s / self.record_s

    @property
    def mb_per_episode(self) -> float:
        """Bag size [MB]."""
        return self.bag_bytes / 1e6


def measure_recorder(
    image_option: str,
    *,
    steps: int = EPISODE_STEPS,
    frames: np.ndarray | None = None,
    directory: Path | None = None,
) -> RecorderThroughput:
    """Record one synthetic episode with camera frames and measure it.

    Args:
        image_option: ``raw``, ``compressed`` (JPEG q90), ``png``, ``every_nth:N`` or ``off``.
        steps: control steps of the episode (400 = the paper's episode length).
        frames: ``(F, H, W, 3)`` uint8 frames, used in turn (a rendered sequence gives the most
            honest sizes); synthetic sim-like 480x640 frames when None.
        directory: where the bag is written (a temporary folder, removed after, when None).
    """
    every, compress = 1, None
    topic, msgtype = topics.CAMERA_IMAGE, RECORDED_TOPICS[topics.CAMERA_IMAGE]
    if image_option == "compressed":
        compress = make_compressor("jpeg")
    elif image_option == "png":
        compress = make_compressor("png")
    elif (match := re.fullmatch(r"every_nth:(\d+)", image_option)) and int(match.group(1)) >= 1:
        every = int(match.group(1))
    elif image_option not in ("raw", "off"):
        raise ConfigError(f"image option {image_option!r} unknown; choose one of {', '.join(IMAGE_OPTIONS)}")
    if compress is not None:
        topic, msgtype = f"{topics.CAMERA_IMAGE}/compressed", COMPRESSED_TYPE
    if frames is None:
        frames = np.stack([sim_like_frame(seed) for seed in range(16)])  # (16, 480, 640, 3)

    episode = make_episode(steps=steps, seed=0, success=True)
    planned = []  # (topic, t, cdr, is_image)
    frame_cursor = 0
    for name, t, cdr in episode_messages(episode):
        planned.append((name, t, cdr, False))
        if name == topics.CLOCK:  # one frame per observation, published with it
            from acorn.bag import messages

            image_cdr = messages.image(t, frames[frame_cursor % len(frames)])
            planned.append((topics.CAMERA_IMAGE, t, image_cdr, True))
            frame_cursor += 1

    with tempfile.TemporaryDirectory(dir=directory) as scratch:
        path = Path(scratch) / "bench_bag"
        input_bytes = written = frame_index = 0
        start = time.perf_counter()
        with BagWriter(path, metadata={"bench": image_option}) as bag:
            for name, recorded_type in RECORDED_TOPICS.items():
                if name != topics.CAMERA_IMAGE:
                    bag.add_topic(name, recorded_type)
            if image_option != "off":
                bag.add_topic(topic, msgtype)
            for name, t, cdr, is_image in planned:
                input_bytes += len(cdr)
                if is_image:
                    keep = image_option != "off" and frame_index % every == 0
                    frame_index += 1
                    if not keep:
                        continue
                    bag.write(topic, t, compress(cdr) if compress else cdr)
                else:
                    bag.write(name, t, cdr)
                written += 1
        record_s = time.perf_counter() - start
        bag_bytes = sum(p.stat().st_size for p in path.iterdir())
    return RecorderThroughput(image_option, steps, written, input_bytes, bag_bytes, record_s)


def format_table(results: list[RecorderThroughput]) -> str:
    """A plain-text table of measurements (one row per image option)."""
    lines = [
        f"{'images':<14}{'live MB/s':>10}{'rec MB/s':>10}{'x realtime':>12}{'MB/episode':>12}",
    ]
    for r in results:
        lines.append(
            f"{r.image_option:<14}{r.live_mb_per_s:>10.1f}{r.record_mb_per_s:>10.1f}"
            f"{r.realtime_factor:>12.1f}{r.mb_per_episode:>12.1f}"
        )
    return "\n".join(lines)
