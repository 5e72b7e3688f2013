"""Which episode a node is in, from the sim's EPISODE_EVENTS (start / end) messages.

The policy node and the safety monitor both follow episodes the same way: a ``start`` opens a
new episode (its re-delivery by the transient-local topic is recognised and ignored), the
matching ``end`` closes it, and observations count as the episode's only from its start stamp on.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

from acorn.deploy.stage_log import Log
from acorn.errors import AcornError
from acorn.payloads import EpisodeEvent, PayloadError
from acorn.sim.constants import step_of

Change = Literal["started", "repeated", "ended", "other"]


class EpisodeEventError(AcornError, ValueError):
    """An EPISODE_EVENTS message that cannot be followed (no integer episode_id / seed, unknown event)."""


@dataclass
class Episode:
    """One episode: its id and seed, the stamp of its reset observation, whether it is running."""

    episode_id: int
    seed: int
    start_ns: int
    active: bool = True
    end_ns: int | None = None  # the stamp of its end event (its last observation), once ended

    def step_of(self, stamp_ns: int) -> int:
        """The episode step of the observation stamped ``stamp_ns`` (0 = the reset observation)."""
        return step_of(stamp_ns, self.start_ns)

    def covers(self, stamp_ns: int) -> bool:
        """Whether an observation stamped ``stamp_ns`` belongs to this episode while it runs."""
        return self.active and stamp_ns >= self.start_ns

    def holds(self, stamp_ns: int) -> bool:
        """Whether a step stamped ``stamp_ns`` is one of this episode's, running or ended: a step
        whose messages arrive after the end event (the end travels on another topic, from another
        node) is still the episode's up to the end's stamp."""
        return stamp_ns >= self.start_ns and (self.active or (self.end_ns is not None and stamp_ns <= self.end_ns))


@dataclass
class EpisodeTracker:
    """The current episode, updated by :meth:`apply` for each EPISODE_EVENTS message."""

    episode: Episode | None = None

    def apply(self, values: dict[str, str], stamp_ns: int) -> Change:
        """Apply one event (its key/values and header stamp); what it changed.

        ``started``: a new episode began (``self.episode`` is it); ``repeated``: the current
        episode's start again; ``ended``: the current episode ended; ``other``: an end of another
        episode (nothing changes).

        Raises:
            EpisodeEventError: the event lacks integer ``episode_id`` / ``seed`` or is neither
                ``start`` nor ``end``.
        """
        try:
            parsed = EpisodeEvent.parse(values)
        except PayloadError as error:
            raise EpisodeEventError(f"an episode event that cannot be followed: {error}") from None
        event, episode_id, seed = parsed.event, parsed.episode_id, parsed.seed
        current = self.episode
        if event == "start":
            if current is not None and (current.episode_id, current.start_ns) == (episode_id, stamp_ns):
                return "repeated"  # transient-local re-delivery
            self.episode = Episode(episode_id, seed, stamp_ns)
            return "started"
        # an end (EpisodeEvent accepts only start and end)
        if current is not None and current.episode_id == episode_id:
            current.active = False
            current.end_ns = stamp_ns
            return "ended"
        return "other"

    def follow(self, values: Mapping[str, str], stamp_ns: int, log: Log) -> Change | None:
        """:meth:`apply`, with an event that cannot be followed logged as a warning (None)."""
        try:
            return self.apply(dict(values), stamp_ns)
        except EpisodeEventError as error:
            log("warning", f"ignoring {error}")
            return None
