"""Demonstration datasets: the writer, the loader and the training references.

Names are imported on first use, so ``import acorn.data.references`` (the safety monitor's
path) pays for neither pyarrow nor PyAV; ``ChunkSampleDataset`` needs torch.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "DatasetWriter": "acorn.data.writer",
    "EpisodeRecorder": "acorn.data.writer",
    "RecordedEpisode": "acorn.data.writer",
    "EpisodeArrays": "acorn.data.dataset",
    "EpisodeDataset": "acorn.data.dataset",
    "EpisodeMeta": "acorn.data.dataset",
    "ChunkSampleDataset": "acorn.data.samples",
    "TrainingReferences": "acorn.data.references",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
