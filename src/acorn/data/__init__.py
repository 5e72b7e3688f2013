"""Demonstration datasets: the writer, the loader and the training references.

``ChunkSampleDataset`` (needs torch) is importable from :mod:`acorn.data.dataset` and
:mod:`acorn.data.samples`; the names below do not import torch.
"""

from acorn.data.dataset import EpisodeArrays, EpisodeDataset, EpisodeMeta
from acorn.data.writer import DatasetWriter, EpisodeRecorder, RecordedEpisode

__all__ = [
    "DatasetWriter",
    "EpisodeArrays",
    "EpisodeDataset",
    "EpisodeMeta",
    "EpisodeRecorder",
    "RecordedEpisode",
]
