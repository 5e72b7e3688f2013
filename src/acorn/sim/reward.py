"""The transfer-cube contact reward (stage 0-4), as gym-aloha's ``TransferCubeTask.get_reward``."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco

from acorn.errors import SimError
from acorn.sim.constants import CUBE_GEOM, LEFT_FINGER_GEOM, RIGHT_FINGER_GEOM, TABLE_GEOM

MAX_REWARD = 4


def contact_stage(*, touch_left: bool, touch_right: bool, touch_table: bool) -> int:
    """Reward stage from three contact facts (later stages override earlier ones).

    1: the right arm's finger touches the cube; 2: ... and the cube is off the table (lifted);
    3: the left arm's finger touches the cube (attempted transfer); 4: ... and the cube is off
    the table (successful transfer).
    """
    reward = 0
    if touch_right:
        reward = 1
    if touch_right and not touch_table:
        reward = 2
    if touch_left:
        reward = 3
    if touch_left and not touch_table:
        reward = 4
    return reward


@dataclass(frozen=True)
class ContactGeoms:
    """Geom ids of the four geoms the reward looks at."""

    cube: int
    table: int
    left_finger: int
    right_finger: int

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> ContactGeoms:
        ids = {}
        for name in (CUBE_GEOM, TABLE_GEOM, LEFT_FINGER_GEOM, RIGHT_FINGER_GEOM):
            geom_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
            if geom_id < 0:
                raise SimError(f"model has no geom {name!r}; is this gym-aloha's transfer-cube MJCF?")
            ids[name] = geom_id
        return cls(ids[CUBE_GEOM], ids[TABLE_GEOM], ids[LEFT_FINGER_GEOM], ids[RIGHT_FINGER_GEOM])


def contact_reward(data: mujoco.MjData, geoms: ContactGeoms) -> int:
    """Reward stage from the contacts currently in ``data`` (filled by mj_step1 / mj_forward).

    Like gym-aloha, a contact counts only with the cube as ``geom1`` (the ordered pair
    ``("red_box", other)``); MuJoCo puts the box first for box-mesh pairs, so this is the
    same set of contacts, and keeping the order keeps the reward identical.
    """
    ncon = data.ncon
    geom1 = data.contact.geom1[:ncon]
    geom2 = data.contact.geom2[:ncon]
    with_cube = set(geom2[geom1 == geoms.cube].tolist())
    return contact_stage(
        touch_left=geoms.left_finger in with_cube,
        touch_right=geoms.right_finger in with_cube,
        touch_table=geoms.table in with_cube,
    )
