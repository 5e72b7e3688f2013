"""What one episode through the stack gave, as the launcher saw it, and the read-back of its bag.

ROS-free (the launcher's stack in the ROS package fills these in; the sweep and its tests read
them): :class:`EpisodeOutcome`, the errors a stack raises, and :func:`check_bag`, the rule that
makes an episode valid only when its bag is one whole episode of its seed.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from acorn.deploy.recording import describe_losses, message_losses
from acorn.errors import AcornError
from acorn.launcher.processes import NodeProcess


class StackError(AcornError):
    """The stack could not be brought up, or a node failed while it ran."""


#: A wait for the next sim step this long is reported with the episode (below the stall timeout).
PAUSE_NOTE_S = 5.0
@dataclass
class EpisodeOutcome:
    """One episode as the launcher saw it. ``valid`` False: not to be scored (see ``reason``)."""

    index: int
    seed: int
    episode_id: int = -1
    valid: bool = False
    success: bool = False
    max_reward: int = 0
    steps: int = 0
    reason: str = ""
    wall_time_s: float = 0.0
    end_event: dict[str, str] = field(default_factory=dict)
    bag: str = ""
    bag_steps: int | None = None  # the steps its bag holds (None: not recorded, or unreadable)
    lost_messages: str = ""  # "<topic> <recorded>/<sent>; ..." where the bag holds fewer than were sent
    longest_pause_s: float = 0.0  # the longest wait for a new sim step (a frozen or starved node)
    pause_step: int = 0  # the step it waited after

    @property
    def pause_note(self) -> str:
        """"PAUSED 15.2 s after step 40" when the loop stood still for :data:`PAUSE_NOTE_S` or more
        (not invalid: lockstep waits, the results are the same; but a person should know)."""
        if self.longest_pause_s < PAUSE_NOTE_S:
            return ""
        return f"PAUSED {self.longest_pause_s:.1f} s after step {self.pause_step}"

    def invalidate(self, reason: str) -> None:
        """Mark the episode not to be scored, saying why."""
        self.valid = False
        self.reason = reason

    @property
    def steps_per_s(self) -> float:
        return self.steps / self.wall_time_s if self.wall_time_s > 0 else 0.0


class NodeDied(StackError):
    """A node process exited while the stack ran."""

    def __init__(self, process: NodeProcess) -> None:
        self.process = process
        super().__init__(
            f"node {process.name} exited with code {process.returncode()} (log {process.log_path}):\n"
            f"{process.log_tail(15)}"
        )


def check_bag(outcome: EpisodeOutcome, path: Path, failure: str | None) -> None:
    """Read ``outcome``'s bag back: the steps it holds, the messages it lost, and whether it is whole
    (:func:`acorn.bag.episodes.check_whole_episode`: the stamps of the joint and pose vectors, not
    their values, which the scorer reads).

    ``failure``: the monitor's reason when its recording failed. The episode becomes invalid when
    the recording failed or the bag is not one whole episode of its seed (the scoring rule of
    :func:`acorn.bag.episodes.read_finished`); lost messages on a topic scoring does not need
    (camera frames) are reported, not invalidating.
    """
    from acorn.bag.episodes import check_whole_episode

    outcome.bag = str(path)
    if failure is not None:
        outcome.invalidate(f"recording failed: {failure}")
    if not path.exists():
        if outcome.valid:
            outcome.invalidate(f"no bag at {path}")
        return
    try:
        outcome.bag_steps, metadata, why = check_whole_episode(path, outcome.seed)
    except (AcornError, OSError) as error:
        if outcome.valid:
            outcome.invalidate(f"bag {path.name} unreadable: {error}")
        return
    outcome.lost_messages = describe_losses(message_losses(metadata))
    if why and outcome.valid:
        outcome.invalidate(f"bag {path.name} {why}")
