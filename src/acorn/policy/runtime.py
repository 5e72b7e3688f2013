"""The deployment-facing ACT: simulator observations in, numpy actions out.

The ROS policy node and the in-process rollout both call :class:`ACTRuntime`; it converts the
frame with :func:`acorn.imaging.to_model_image` (the one conversion training uses too), runs
the model without gradients on CPU and returns float64 numpy arrays in raw action units
(radians; grippers normalised as in the sim).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from acorn.errors import ConfigError
from acorn.imaging import to_model_image
from acorn.policy.configuration_act import IMAGE_KEY, STATE_KEY, ACTConfig
from acorn.policy.modeling_act import ACTPolicy


class ACTRuntime:
    """Wraps an :class:`ACTPolicy` for observations of :class:`acorn.sim.Observation` form.

    An observation needs ``qpos`` ``(14,)`` and ``image`` ``(H, W, 3)`` uint8 whose size is a
    multiple of the config's ``image_size``.
    """

    def __init__(self, policy: ACTPolicy) -> None:
        self.policy = policy.eval()
        self.config: ACTConfig = policy.config

    def _batch(self, observation: Any) -> dict[str, torch.Tensor]:
        qpos = np.asarray(observation.qpos, dtype=np.float32)
        if qpos.shape != (self.config.state_dim,):
            raise ConfigError(f"observation qpos must have shape ({self.config.state_dim},), got {qpos.shape}")
        if observation.image is None:
            raise ConfigError("the ACT policy needs camera images: the observation has none "
                              "(enable rendering in SimConfig)")
        image = to_model_image(observation.image, self.config.image_size)  # (3, h, w)
        return {
            STATE_KEY: torch.from_numpy(qpos).unsqueeze(0),  # (1, 14)
            IMAGE_KEY: torch.from_numpy(image).unsqueeze(0),  # (1, 3, h, w)
        }

    def reset(self) -> None:
        """Empty the action queue (call at every episode start)."""
        self.policy.reset()

    def select_action(self, observation: Any) -> np.ndarray:
        """The action ``(14,)`` for this step (queue of ``n_action_steps`` or ensembling).

        While the queue holds actions the observation is not looked at, so it may come without
        a camera frame (a sim with ``image_period = n_action_steps`` renders only the frames a
        chunk is predicted from).
        """
        batch = self._batch(observation) if self.policy.needs_observation else {}
        action = self.policy.select_action(batch)  # (1, 14)
        return action[0].numpy().astype(np.float64)

    @property
    def image_period(self) -> int:
        """Every how many steps :meth:`select_action` looks at a camera frame (from an episode's
        step 0): ``n_action_steps``, which temporal ensembling forces to 1 (ACTConfig checks)."""
        return self.config.n_action_steps

    def predict_action_chunk(self, observation: Any) -> np.ndarray:
        """A fresh chunk ``(k, 14)`` for this observation; does not touch the queue."""
        chunk = self.policy.predict_action_chunk(self._batch(observation))  # (1, k, 14)
        return chunk[0].numpy().astype(np.float64)
