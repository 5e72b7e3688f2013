"""Training samples for chunked policies (ACT): observation at ``t``, the next ``k`` actions.

Images go through :func:`acorn.imaging.to_model_image`, the one conversion deployment uses too.
Decoding and converting 20 000 frames takes minutes on a CPU, so it happens once per image size
and the result is cached: in memory, and on disk under ``DIR/cache/`` (when writable) so the next
training run starts in seconds. The cache holds the *exact* block sums as uint16 (a block mean of
uint8 pixels is ``k / n`` with ``k`` an integer), 2 bytes per value instead of 4; rebuilding the
float32 image from it gives the same bits as ``to_model_image``. The sums are computed with
integer reductions (6x faster than ``to_model_image``'s float path); the first frame of every
episode is checked against ``to_model_image`` itself when the cache is built, so the two can
never drift apart silently.
"""

from __future__ import annotations

import concurrent.futures
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset
from tqdm import tqdm

from acorn.data import format as fmt
from acorn.data.dataset import EpisodeDataset
from acorn.errors import ConfigError, DatasetError
from acorn.imaging import to_model_image

CACHE_DIR = "cache"
LOAD_THREADS = 2


def _block_count(source: tuple[int, int], target: tuple[int, int]) -> int:
    return (source[0] // target[0]) * (source[1] // target[1])


def sums_to_image(sums: np.ndarray, count: int) -> np.ndarray:
    """Rebuild ``to_model_image``'s float32 output from uint16 block sums ``(..., 3, h, w)``."""
    # bit for bit what to_model_image gives (tested): numpy's float32 mean of integer pixels is the
    # exact block sum / count rounded to float32, then / 255 in float32
    means = (sums.astype(np.float64) / count).astype(np.float32)
    return means / np.float32(255.0)


def block_sums(frame: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """``(3, h, w)`` uint16 sums of the ``H/h x W/w`` pixel blocks of an ``(H, W, 3)`` uint8 frame."""
    height, width = frame.shape[:2]
    target_h, target_w = size
    factor_h, factor_w = height // target_h, width // target_w
    rows = frame.reshape(target_h, factor_h, width * 3).sum(axis=1, dtype=np.uint16)  # (h, W*3)
    blocks = rows.reshape(target_h, target_w, factor_w, 3).sum(axis=2, dtype=np.uint16)  # (h, w, 3)
    return np.ascontiguousarray(blocks.transpose(2, 0, 1))  # (3, h, w)


class ImageCache:
    """Per-episode ``(T, 3, h, w)`` uint16 block sums of the top camera at one model size."""

    def __init__(self, dataset: EpisodeDataset, image_size: tuple[int, int],
                 cache_dir: Path | None | bool = True, progress: bool = True) -> None:
        self.dataset = dataset
        self.image_size = (int(image_size[0]), int(image_size[1]))
        self.count = _block_count(dataset.image_size, self.image_size)
        if 255 * self.count > np.iinfo(np.uint16).max:
            raise ConfigError(f"image size {self.image_size} is too small for the stored "
                              f"{dataset.image_size} frames (blocks of {self.count} pixels); "
                              "use at most 257 pixels per block")
        # check the size once, with the conversion's own error message
        to_model_image(np.zeros((*dataset.image_size, 3), np.uint8), self.image_size)
        if cache_dir is True:
            cache_dir = dataset.root / CACHE_DIR / f"{fmt.IMAGE_TOP}.{self.image_size[0]}x{self.image_size[1]}"
        self.cache_dir: Path | None = cache_dir if isinstance(cache_dir, Path) else None
        self._sums: dict[int, np.ndarray] = {}
        self.progress = progress

    def _file(self, index: int) -> Path | None:
        return None if self.cache_dir is None else self.cache_dir / f"episode_{index:06d}.npy"

    def load(self, indices: Sequence[int]) -> None:
        """Make sure the episodes are in memory, decoding those not cached on disk."""
        todo = [i for i in indices if i not in self._sums]
        bar = tqdm(total=len(todo), desc=f"images {self.image_size[0]}x{self.image_size[1]}",
                   unit="episode", disable=not self.progress or not todo, leave=False)
        # video decoding and numpy reductions release the GIL: two threads use both cores
        with concurrent.futures.ThreadPoolExecutor(max_workers=LOAD_THREADS) as pool:
            for index, sums in zip(todo, pool.map(self._load_one, todo), strict=True):
                self._sums[index] = sums
                bar.update()
        bar.close()

    def _load_one(self, index: int) -> np.ndarray:
        length = self.dataset.episodes[index].length
        shape = (length, 3, *self.image_size)
        path = self._file(index)
        if path is not None and path.is_file():
            try:
                cached: np.ndarray = np.load(path, allow_pickle=False)
                if cached.shape == shape and cached.dtype == np.uint16:
                    return cached
            except (OSError, ValueError):
                pass  # a broken cache file is rebuilt below
        frames = self.dataset.frames(index)  # (T, H, W, 3) uint8
        sums = np.empty(shape, dtype=np.uint16)
        for t, frame in enumerate(frames):
            sums[t] = block_sums(frame, self.image_size)
        reference = to_model_image(frames[0], self.image_size)  # (3, h, w) float32 in [0, 1]
        if not np.array_equal(sums_to_image(sums[0], self.count), reference):
            raise DatasetError("internal: the image cache does not reproduce to_model_image exactly")
        if path is not None:
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                tmp = path.with_suffix(".tmp.npy")
                np.save(tmp, sums, allow_pickle=False)
                tmp.replace(path)
            except OSError:
                self.cache_dir = None  # read-only dataset: keep the cache in memory only
        return sums

    def image(self, index: int, t: int) -> np.ndarray:
        """``(3, h, w)`` float32 in [0, 1], equal to ``to_model_image(frame_t)``."""
        if index not in self._sums:
            self.load([index])
        return sums_to_image(self._sums[index][t], self.count)


class ChunkSampleDataset(Dataset[dict[str, torch.Tensor]]):
    """ACT training samples from an :class:`EpisodeDataset`.

    Item ``i`` is step ``t`` of some episode::

        "observation.state":       float32 (14,)       qpos at t
        "observation.images.top":  float32 (3, h, w)   to_model_image(frame_t, image_size)
        "action":                  float32 (k, 14)     actions t .. t+k-1
        "action_is_pad":           bool (k,)           True where t+j is past the episode end

    Padding repeats the episode's last action (what LeRobot's clamped ``delta_timestamps`` give);
    the mask is what the loss must use.

    Args:
        dataset: the opened dataset.
        chunk_size: ``k`` >= 1.
        image_size: model image ``(h, w)``; must divide the stored frame size.
        episode_indices: the episodes to sample from (default: all), e.g. a train split.
        cache_dir: ``True`` (default) caches converted images under ``DIR/cache``; a path puts
            them there; ``None`` keeps them in memory only.
        preload: decode every requested episode now (default) rather than on first access.
    """

    def __init__(self, dataset: EpisodeDataset, *, chunk_size: int, image_size: tuple[int, int],
                 episode_indices: Sequence[int] | None = None, cache_dir: Path | None | bool = True,
                 preload: bool = True, progress: bool = True) -> None:
        if int(chunk_size) < 1:
            raise ConfigError(f"chunk_size must be >= 1, got {chunk_size}")
        self.dataset = dataset
        self.chunk_size = int(chunk_size)
        indices = list(range(len(dataset))) if episode_indices is None else [int(i) for i in episode_indices]
        if not indices:
            raise ConfigError("episode_indices is empty; give at least one episode")
        for index in indices:
            dataset._check_index(index)
        self.episode_indices = indices
        self.images = ImageCache(dataset, image_size, cache_dir=cache_dir, progress=progress)
        # (episode, t) of every sample, flat
        lengths = [dataset.episodes[i].length for i in indices]
        self._episode_of = np.repeat(np.asarray(indices, dtype=np.int64), lengths)
        self._step_of = np.concatenate([np.arange(n, dtype=np.int64) for n in lengths])
        if preload:
            self.images.load(indices)

    def __len__(self) -> int:
        return int(self._episode_of.shape[0])

    def __getitem__(self, item: int) -> dict[str, torch.Tensor]:
        if not -len(self) <= item < len(self):
            raise IndexError(f"sample {item} out of range (0..{len(self) - 1})")
        episode = int(self._episode_of[item])
        t = int(self._step_of[item])
        arrays = self.dataset.arrays(episode)
        length = arrays.action.shape[0]
        steps = np.arange(t, t + self.chunk_size)  # (k,)
        is_pad = steps >= length  # (k,)
        actions = arrays.action[np.minimum(steps, length - 1)]  # (k, 14), last action repeated
        return {
            fmt.STATE: torch.from_numpy(arrays.qpos[t].astype(np.float32)),  # (14,)
            fmt.IMAGE_TOP: torch.from_numpy(self.images.image(episode, t)),  # (3, h, w)
            fmt.ACTION: torch.from_numpy(actions.astype(np.float32)),  # (k, 14)
            "action_is_pad": torch.from_numpy(is_pad),  # (k,)
        }
