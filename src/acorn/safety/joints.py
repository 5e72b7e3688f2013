"""The paper's joint groups for TDL (Figs. 3-4), as indices into the 14-D action."""

from __future__ import annotations

from typing import Final

from acorn.sim.constants import JOINT_NAMES


def _indices(*joints: str) -> tuple[int, ...]:
    return tuple(i for i, name in enumerate(JOINT_NAMES) if name.split("_arm_")[1] in joints)


#: group name -> indices of both arms' joints in the group. Grippers are in neither group.
JOINT_GROUPS: Final[dict[str, tuple[int, ...]]] = {
    # "critical for precision manipulation": shoulder, elbow, forearm roll
    "high_priority": _indices("shoulder", "elbow", "forearm_roll"),
    # "gross positioning and orientation": waist, wrist angle, wrist rotate
    "secondary": _indices("waist", "wrist_angle", "wrist_rotate"),
}

__all__ = ["JOINT_GROUPS", "JOINT_NAMES"]
