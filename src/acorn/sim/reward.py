"""The tasks' contact rewards (stage 0-4), as gym-aloha's ``TransferCubeTask`` and ``InsertionTask``
``get_reward``: each a pure function of contact facts, and a class that reads those facts from the
contacts MuJoCo found."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco

from acorn.errors import SimError
from acorn.sim.constants import (
    CUBE_GEOM,
    LEFT_FINGER_GEOM,
    PEG_GEOM,
    PIN_GEOM,
    RIGHT_FINGER_GEOM,
    SOCKET_GEOMS,
    TABLE_GEOM,
)

MAX_REWARD = 4


def contact_stage(*, touch_left: bool, touch_right: bool, touch_table: bool) -> int:
    """Transfer-cube reward stage from three contact facts (later stages override earlier ones).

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


def insertion_stage(
    *,
    touch_left: bool,
    touch_right: bool,
    peg_on_table: bool,
    socket_on_table: bool,
    peg_touches_socket: bool,
    pin_touched: bool,
) -> int:
    """Insertion reward stage from six contact facts (later stages override earlier ones).

    1: the left finger touches the socket and the right finger the peg; 2: ... with both off
    the table (both grasped and lifted); 3: the peg touches the socket, both off the table
    (aligned, entering); 4: the peg touches the pin inside the socket (inserted).
    """
    lifted = not peg_on_table and not socket_on_table
    reward = 0
    if touch_left and touch_right:
        reward = 1
    if touch_left and touch_right and lifted:
        reward = 2
    if peg_touches_socket and lifted:
        reward = 3
    if pin_touched:
        reward = 4
    return reward


def _geom_ids(model: mujoco.MjModel, names: tuple[str, ...], task: str) -> dict[str, int]:
    ids = {}
    for name in names:
        geom_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
        if geom_id < 0:
            raise SimError(f"model has no geom {name!r}; is this gym-aloha's {task} MJCF?")
        ids[name] = geom_id
    return ids


def _contact_pairs(data: mujoco.MjData) -> set[tuple[int, int]]:
    """The ordered ``(geom1, geom2)`` pairs of the current contacts (filled by mj_step1 / mj_forward).

    Ordered as gym-aloha compares them: ``("red_box", finger)`` is not ``(finger, "red_box")``.
    MuJoCo orders a pair by its geoms' types and ids, so for these models the objects come first
    and the ordered set is the set of contacts; keeping the order keeps the reward identical.
    """
    ncon = data.ncon
    return set(zip(data.contact.geom1[:ncon].tolist(), data.contact.geom2[:ncon].tolist(), strict=True))


@dataclass(frozen=True)
class ContactGeoms:
    """Transfer-cube reward: the geom ids of the four geoms it looks at."""

    cube: int
    table: int
    left_finger: int
    right_finger: int

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> ContactGeoms:
        ids = _geom_ids(model, (CUBE_GEOM, TABLE_GEOM, LEFT_FINGER_GEOM, RIGHT_FINGER_GEOM), "transfer-cube")
        return cls(ids[CUBE_GEOM], ids[TABLE_GEOM], ids[LEFT_FINGER_GEOM], ids[RIGHT_FINGER_GEOM])

    def __call__(self, data: mujoco.MjData) -> int:
        """Reward stage of the contacts currently in ``data``."""
        return contact_reward(data, self)


def contact_reward(data: mujoco.MjData, geoms: ContactGeoms) -> int:
    """Transfer-cube reward stage from the contacts currently in ``data`` (cube as ``geom1``)."""
    ncon = data.ncon
    geom1 = data.contact.geom1[:ncon]
    geom2 = data.contact.geom2[:ncon]
    with_cube = set(geom2[geom1 == geoms.cube].tolist())
    return contact_stage(
        touch_left=geoms.left_finger in with_cube,
        touch_right=geoms.right_finger in with_cube,
        touch_table=geoms.table in with_cube,
    )


@dataclass(frozen=True)
class InsertionGeoms:
    """Insertion reward: the geom ids of the peg, the socket's walls, the pin, table and fingers."""

    peg: int
    sockets: tuple[int, ...]
    pin: int
    table: int
    left_finger: int
    right_finger: int

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> InsertionGeoms:
        names = (PEG_GEOM, *SOCKET_GEOMS, PIN_GEOM, TABLE_GEOM, LEFT_FINGER_GEOM, RIGHT_FINGER_GEOM)
        ids = _geom_ids(model, names, "insertion")
        return cls(
            ids[PEG_GEOM], tuple(ids[name] for name in SOCKET_GEOMS), ids[PIN_GEOM], ids[TABLE_GEOM],
            ids[LEFT_FINGER_GEOM], ids[RIGHT_FINGER_GEOM],
        )

    def __call__(self, data: mujoco.MjData) -> int:
        """Reward stage of the contacts currently in ``data``."""
        pairs = _contact_pairs(data)
        return insertion_stage(
            touch_left=any((socket, self.left_finger) in pairs for socket in self.sockets),
            touch_right=(self.peg, self.right_finger) in pairs,
            peg_on_table=(self.peg, self.table) in pairs,
            socket_on_table=any((socket, self.table) in pairs for socket in self.sockets),
            peg_touches_socket=any((self.peg, socket) in pairs for socket in self.sockets),
            pin_touched=(self.peg, self.pin) in pairs,
        )
