"""Episode videos: RGB frames <-> MP4 (H.264) through PyAV.

H.264 in yuv420p at a low CRF is what LeRobot datasets use too (theirs AV1); it keeps a
400-frame 480x640 episode at a few MB instead of ~370 MB raw. It is lossy: decoded pixels differ
from the rendered ones by a few grey levels (measured in ``tests/data``), which is below what the
policy's block-averaged input resolves and far below the paper's action noise.
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import av
import numpy as np

from acorn.errors import DatasetError

CODEC = "libx264"
PIXEL_FORMAT = "yuv420p"
DEFAULT_CRF = 18


class VideoWriter:
    """Write ``(H, W, 3)`` uint8 RGB frames to an MP4 file, one frame per control step.

    A context manager; the file is complete only after :meth:`close` (or leaving the block).
    """

    def __init__(self, path: Path, *, height: int, width: int, fps: int, crf: int = DEFAULT_CRF):
        if height % 2 or width % 2:
            raise DatasetError(f"video frames need even sizes for {PIXEL_FORMAT}, got {height}x{width}")
        self.path = path
        self.height, self.width = height, width
        self._container = av.open(str(path), mode="w")
        self._stream: av.VideoStream = self._container.add_stream(CODEC, rate=fps)  # type: ignore[assignment]
        self._stream.width, self._stream.height = width, height
        self._stream.pix_fmt = PIXEL_FORMAT
        self._stream.time_base = Fraction(1, fps)
        # veryfast keeps encoding well above the sim's frame rate on one core; crf 18 is
        # visually lossless. One thread: collection already runs one worker per core.
        self._stream.options = {"crf": str(crf), "preset": "veryfast"}
        self._stream.thread_count = 1
        self._count = 0

    def write(self, frame: np.ndarray) -> None:
        if frame.shape != (self.height, self.width, 3) or frame.dtype != np.uint8:
            raise DatasetError(
                f"expected a ({self.height}, {self.width}, 3) uint8 frame, got {frame.shape} {frame.dtype}"
            )
        video_frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(frame), format="rgb24")
        video_frame.pts = self._count
        for packet in self._stream.encode(video_frame):
            self._container.mux(packet)
        self._count += 1

    def close(self) -> None:
        for packet in self._stream.encode():  # flush
            self._container.mux(packet)
        self._container.close()

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


def read_frames(path: Path, *, expected: int | None = None) -> np.ndarray:
    """Decode every frame of ``path`` to ``(T, H, W, 3)`` uint8 RGB.

    Raises:
        DatasetError: the file is missing, not a decodable video, or has not ``expected`` frames.
    """
    if not path.is_file():
        raise DatasetError(f"video file {path} is missing")
    try:
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            stream.thread_type = "AUTO"
            frames = [frame.to_ndarray(format="rgb24") for frame in container.decode(stream)]
    except (av.FFmpegError, IndexError) as error:
        raise DatasetError(f"video file {path} cannot be decoded: {error}") from error
    if expected is not None and len(frames) != expected:
        raise DatasetError(f"video file {path} has {len(frames)} frames, expected {expected}")
    if not frames:
        raise DatasetError(f"video file {path} has no frames")
    return np.stack(frames)  # (T, H, W, 3)


def concatenate_videos(inputs: list[Path], output: Path) -> None:
    """Join MP4 files of one codec and size into ``output`` without re-encoding.

    The packets are copied through FFmpeg's concat demuxer, as LeRobot's
    ``concatenate_video_files`` does, so every frame decodes to the same pixels as in its own
    file and file ``k`` starts at the summed duration of the files before it.
    """
    if not inputs:
        raise DatasetError("no video to concatenate")
    if output.exists():
        raise DatasetError(f"{output} exists already, not overwriting")
    listing = output.with_name(output.name + ".ffconcat")
    listing.write_text("ffconcat version 1.0\n" + "".join(f"file '{p.resolve()}'\n" for p in inputs))
    try:
        with av.open(str(listing), format="concat", options={"safe": "0"}) as source, \
                av.open(str(output), mode="w", options={"movflags": "faststart"}) as target:
            video = source.streams.video[0]
            stream = target.add_stream_from_template(template=video, opaque=True)
            stream.time_base = video.time_base
            for packet in source.demux(video):
                if packet.dts is None:  # the demuxer's flush packet
                    continue
                packet.stream = stream
                target.mux(packet)
    except av.FFmpegError as error:
        output.unlink(missing_ok=True)
        raise DatasetError(f"cannot concatenate {len(inputs)} videos into {output}: {error}") from error
    finally:
        listing.unlink(missing_ok=True)


def read_frame_range(path: Path, *, start: int, count: int, fps: int) -> np.ndarray:
    """Decode frames ``start .. start+count-1`` (by time, frame ``i`` at ``i / fps`` s) of ``path``.

    Seeks to the key frame at or before ``start`` (an episode of a concatenated file starts
    with one) and decodes from there: ``(count, H, W, 3)`` uint8 RGB.
    """
    if not path.is_file():
        raise DatasetError(f"video file {path} is missing")
    frames: list[np.ndarray] = []
    try:
        with av.open(str(path)) as container:
            stream = container.streams.video[0]
            time_base = stream.time_base
            if time_base is None:
                raise DatasetError(f"video file {path} has no time base")
            container.seek(int(start / fps / time_base), stream=stream, backward=True)
            for frame in container.decode(stream):
                if frame.pts is None:
                    raise DatasetError(f"video file {path} has a frame without a timestamp")
                index = round(float(frame.pts * time_base) * fps)
                if index >= start + count:
                    break
                if index >= start:
                    frames.append(frame.to_ndarray(format="rgb24"))
    except av.FFmpegError as error:
        raise DatasetError(f"video file {path} cannot be decoded: {error}") from error
    if len(frames) != count:
        raise DatasetError(f"video file {path} has {len(frames)} frames in [{start}, {start + count}), "
                           f"expected {count}")
    return np.stack(frames)  # (count, H, W, 3)
