"""The scripted expert as a policy (privileged: it plans from the episode's object poses)."""

from __future__ import annotations

import numpy as np

from acorn.errors import ConfigError, SimError
from acorn.expert.planner import ExpertPlan, plan_episode, plan_from_object_pose
from acorn.sim import Observation
from acorn.sim.tasks import task_spec
from acorn.task import DEFAULT_TASK

#: ACT's usual chunk length [control steps].
DEFAULT_CHUNK_SIZE = 100


class ExpertPolicy:
    """Replays the planned joint commands, indexed by ``observation.step``.

    ``reset(seed)`` plans from the seed alone (what a ROS node knowing only the episode seed
    does); ``reset()`` without a seed plans at the first observation from its privileged
    ``object_pose`` (identical at step 0, since the reset places the objects exactly there).
    Past the end of the plan the last command is held. ``task`` is the task it scripts.
    """

    def __init__(self, chunk_size: int = DEFAULT_CHUNK_SIZE, *, task: str = DEFAULT_TASK) -> None:
        if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
            raise ConfigError(f"chunk_size must be a positive int, got {chunk_size!r}")
        task_spec(task)  # refuses an unknown task now, not at the first episode
        self.chunk_size = chunk_size
        self.task = task
        self._plan: ExpertPlan | None = None

    @property
    def plan(self) -> ExpertPlan | None:
        """The current episode's plan (None until planned)."""
        return self._plan

    def reset(self, seed: int | None = None) -> None:
        """Start an episode; plan now for ``seed``, or at the first observation if None."""
        self._plan = None if seed is None else plan_episode(seed, task=self.task)

    def _plan_for(self, observation: Observation) -> ExpertPlan:
        if self._plan is None:
            if observation.step != 0:
                raise SimError(
                    "ExpertPolicy has no plan: call reset(seed), or reset() before the episode's first "
                    f"observation (got step {observation.step})"
                )
            self._plan = plan_from_object_pose(observation.object_pose, task=self.task)
        return self._plan

    def select_action(self, observation: Observation) -> np.ndarray:
        """``(14,)`` command for ``observation.step``."""
        actions = self._plan_for(observation).actions  # (T, 14)
        return np.array(actions[min(observation.step, len(actions) - 1)])

    def predict_action_chunk(self, observation: Observation, k: int | None = None) -> np.ndarray:
        """``(k, 14)`` commands for steps ``observation.step ...`` (last command repeated past the end)."""
        k = self.chunk_size if k is None else k
        if isinstance(k, bool) or not isinstance(k, int) or k < 1:
            raise ConfigError(f"chunk length k must be a positive int, got {k!r}")
        actions = self._plan_for(observation).actions  # (T, 14)
        indices = np.minimum(np.arange(observation.step, observation.step + k), len(actions) - 1)  # (k,)
        return actions[indices].copy()
