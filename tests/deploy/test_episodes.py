"""EpisodeTracker: following episodes from the sim's start / end events."""

from __future__ import annotations

import pytest

from acorn.deploy.episodes import EpisodeEventError, EpisodeTracker
from acorn.sim.constants import DT_NS


def event(kind: str, episode_id: int, seed: int = 7) -> dict[str, str]:
    return {"event": kind, "episode_id": str(episode_id), "seed": str(seed)}


def test_a_start_opens_an_episode_whose_steps_count_from_its_stamp() -> None:
    tracker = EpisodeTracker()
    assert tracker.apply(event("start", 0), 100 * DT_NS) == "started"
    episode = tracker.episode
    assert episode is not None and (episode.episode_id, episode.seed, episode.start_ns) == (0, 7, 100 * DT_NS)
    assert episode.step_of(103 * DT_NS) == 3
    assert episode.covers(100 * DT_NS) and not episode.covers(99 * DT_NS)


def test_a_re_delivered_start_changes_nothing_and_the_matching_end_closes() -> None:
    tracker = EpisodeTracker()
    tracker.apply(event("start", 0), 100 * DT_NS)
    first = tracker.episode
    assert tracker.apply(event("start", 0), 100 * DT_NS) == "repeated" and tracker.episode is first
    assert tracker.apply(event("end", 5), 150 * DT_NS) == "other" and first is not None and first.active
    assert tracker.apply(event("end", 0), 150 * DT_NS) == "ended"
    assert not first.active and not first.covers(120 * DT_NS)
    assert tracker.apply(event("start", 1, seed=8), 151 * DT_NS) == "started"
    assert tracker.episode is not None and tracker.episode.seed == 8


@pytest.mark.parametrize(
    ("values", "match"),
    [({"event": "start", "episode_id": "x", "seed": "1"}, "episode_id='x' is not int"),
     ({"event": "start", "episode_id": "1"}, "no 'seed'"),
     ({"event": "pause", "episode_id": "1", "seed": "1"}, "event='pause' is neither 'start' nor 'end'")],
)
def test_an_event_that_cannot_be_followed_says_why(values: dict[str, str], match: str) -> None:
    tracker = EpisodeTracker()
    with pytest.raises(EpisodeEventError, match=match):
        tracker.apply(values, 0)
    assert tracker.episode is None
