"""Pairing the camera image and the joint state of one control step by their shared stamp.

sim_bridge_node publishes every message of a control step with the same ``header.stamp`` (the
sim time of that step, in nanoseconds), but over DDS the image and the joint state arrive
independently: either may come first, a best-effort image may never come. The pairer holds the
halves it has seen, keyed by stamp, and hands out a pair as soon as both halves of one stamp are
in. Halves older than a completed pair can never be completed usefully (the policy acts on the
newest state), so they are dropped and counted.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

ImageT = TypeVar("ImageT")
StateT = TypeVar("StateT")


@dataclass(frozen=True)
class Pair(Generic[ImageT, StateT]):
    """An image and a joint state that carry the same stamp ``stamp_ns`` [ns]."""

    stamp_ns: int
    image: ImageT
    state: StateT


@dataclass
class ObservationPairer(Generic[ImageT, StateT]):
    """Matches image and joint-state halves by exact stamp.

    Attributes:
        max_pending: most stamps held incomplete at once; the oldest is dropped beyond it, so a
            stream whose partner never arrives cannot grow memory.
        dropped: halves thrown away unpaired (superseded by a newer pair, or evicted).
    """

    max_pending: int = 16
    dropped: int = 0
    _images: dict[int, ImageT] = field(default_factory=dict)
    _states: dict[int, StateT] = field(default_factory=dict)
    _last_paired_ns: int | None = None

    def add_image(self, stamp_ns: int, image: ImageT) -> Pair[ImageT, StateT] | None:
        """Add an image; return the completed pair if its joint state is already in."""
        if self._is_superseded(stamp_ns):
            self.dropped += 1
            return None
        state = self._states.pop(stamp_ns, None)
        if state is None:
            self._images[stamp_ns] = image
            self._evict(self._images)
            return None
        return self._complete(Pair(stamp_ns, image, state))

    def add_state(self, stamp_ns: int, state: StateT) -> Pair[ImageT, StateT] | None:
        """Add a joint state; return the completed pair if its image is already in."""
        if self._is_superseded(stamp_ns):
            self.dropped += 1
            return None
        image = self._images.pop(stamp_ns, None)
        if image is None:
            self._states[stamp_ns] = state
            self._evict(self._states)
            return None
        return self._complete(Pair(stamp_ns, image, state))

    def clear(self) -> None:
        """Forget every pending half and the last paired stamp (episode start)."""
        self._images.clear()
        self._states.clear()
        self._last_paired_ns = None

    @property
    def pending(self) -> int:
        """Number of halves waiting for their partner."""
        return len(self._images) + len(self._states)

    def _is_superseded(self, stamp_ns: int) -> bool:
        return self._last_paired_ns is not None and stamp_ns <= self._last_paired_ns

    def _complete(self, pair: Pair[ImageT, StateT]) -> Pair[ImageT, StateT]:
        self._last_paired_ns = pair.stamp_ns
        for pending in (self._images, self._states):
            old = [stamp for stamp in pending if stamp < pair.stamp_ns]
            for stamp in old:
                del pending[stamp]
            self.dropped += len(old)
        return pair

    def _evict(self, pending: dict[int, Any]) -> None:
        while len(pending) > self.max_pending:
            del pending[min(pending)]
            self.dropped += 1
