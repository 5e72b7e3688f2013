"""ChunkSampleDataset: shapes, chunking, padding at the episode end, image conversion, cache."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from acorn.data import EpisodeDataset
from acorn.data.dataset import ChunkSampleDataset
from acorn.errors import ConfigError
from acorn.imaging import to_model_image

MODEL_SIZE = (24, 32)


def _samples(root: Path, chunk_size: int = 5, **kwargs: object) -> ChunkSampleDataset:
    return ChunkSampleDataset(EpisodeDataset.open(root), chunk_size=chunk_size,
                              image_size=MODEL_SIZE, progress=False, **kwargs)  # type: ignore[arg-type]


def test_one_sample_per_step_of_every_episode(synthetic_dataset: Path) -> None:
    assert len(_samples(synthetic_dataset)) == 12 + 7 + 9


def test_sample_shapes_and_dtypes(synthetic_dataset: Path) -> None:
    item = _samples(synthetic_dataset, chunk_size=5)[3]
    assert item["observation.state"].shape == (14,) and item["observation.state"].dtype == torch.float32
    assert item["observation.images.top"].shape == (3, *MODEL_SIZE)
    assert item["observation.images.top"].dtype == torch.float32
    assert item["action"].shape == (5, 14) and item["action"].dtype == torch.float32
    assert item["action_is_pad"].shape == (5,) and item["action_is_pad"].dtype == torch.bool


def test_chunk_holds_the_next_k_actions_from_t(synthetic_dataset: Path) -> None:
    item = _samples(synthetic_dataset, chunk_size=4)[12 + 2]  # episode 1, t = 2
    assert item["observation.state"][0].item() == 102.5
    assert item["action"][:, 0].tolist() == [102, 103, 104, 105]
    assert not item["action_is_pad"].any()


def test_chunk_past_the_episode_end_is_padded_with_the_last_action(synthetic_dataset: Path) -> None:
    item = _samples(synthetic_dataset, chunk_size=5)[12 + 5]  # episode 1 (7 steps), t = 5
    assert item["action"][:, 0].tolist() == [105, 106, 106, 106, 106]
    assert item["action_is_pad"].tolist() == [False, False, True, True, True]


def test_images_equal_the_shared_conversion_of_the_decoded_frame(synthetic_dataset: Path) -> None:
    dataset = EpisodeDataset.open(synthetic_dataset)
    samples = ChunkSampleDataset(dataset, chunk_size=2, image_size=MODEL_SIZE, progress=False)
    frame = dataset.frames(2)[4]
    expected = to_model_image(frame, MODEL_SIZE)
    np.testing.assert_array_equal(samples[12 + 7 + 4]["observation.images.top"].numpy(), expected)


def test_disk_cache_is_reused_by_a_second_dataset(synthetic_dataset: Path) -> None:
    first = _samples(synthetic_dataset)
    cache_files = sorted((synthetic_dataset / "cache").rglob("*.npy"))
    assert len(cache_files) == 3
    second = _samples(synthetic_dataset)
    torch.testing.assert_close(first[20]["observation.images.top"], second[20]["observation.images.top"],
                               rtol=0, atol=0)


def test_episode_subset_restricts_the_samples(synthetic_dataset: Path) -> None:
    samples = _samples(synthetic_dataset, episode_indices=[2], cache_dir=None)
    assert len(samples) == 9
    assert samples[0]["action"][0, 0].item() == 200


def test_bad_chunk_size_is_rejected(synthetic_dataset: Path) -> None:
    with pytest.raises(ConfigError, match="chunk_size must be >= 1"):
        _samples(synthetic_dataset, chunk_size=0)


def test_image_size_that_does_not_divide_the_frames_is_rejected(synthetic_dataset: Path) -> None:
    with pytest.raises(ConfigError, match="must divide"):
        ChunkSampleDataset(EpisodeDataset.open(synthetic_dataset), chunk_size=2, image_size=(25, 32),
                           progress=False)


def test_works_with_a_torch_dataloader(synthetic_dataset: Path) -> None:
    loader = torch.utils.data.DataLoader(_samples(synthetic_dataset, chunk_size=3), batch_size=8,
                                         shuffle=True, generator=torch.Generator().manual_seed(0))
    batch = next(iter(loader))
    assert batch["action"].shape == (8, 3, 14)
    assert batch["observation.images.top"].shape == (8, 3, *MODEL_SIZE)


@pytest.mark.parametrize("size", [(480, 640), (240, 320), (96, 128), (30, 40)])
def test_integer_block_sums_reproduce_the_shared_conversion_bit_for_bit(size: tuple[int, int]) -> None:
    from acorn.data.samples import block_sums, sums_to_image

    frame = np.random.default_rng(0).integers(0, 256, (480, 640, 3), dtype=np.uint8)
    count = (480 // size[0]) * (640 // size[1])
    np.testing.assert_array_equal(sums_to_image(block_sums(frame, size), count), to_model_image(frame, size))
