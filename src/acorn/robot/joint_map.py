"""A robot's joint names and gripper units <-> the policy's 14-D vector (``acorn.task.JOINT_NAMES``).

A robot driven through ros2_control publishes ``sensor_msgs/JointState`` with its own joint names,
in an order of its own, often with more joints than the policy uses (finger joints, a mobile
base), and its grippers in its own units (an Interbotix gripper joint in radians, not the sim's
normalised 0 closed ... 1 open). A joint map, one YAML file, says for each policy joint which robot
joint it is and, for the two grippers, the robot's value at closed and at open::

    name: interbotix_aloha
    joints:                      # policy joint -> robot joint, all 14
      left_arm_waist: follower_left/waist
      ...
    grippers:                    # robot units at policy 0 (closed) and 1 (open); linear between
      left_arm_gripper: {closed: -0.6213, open: 1.4910}

Arm joints pass through unchanged (radians both sides). A robot whose JointState lacks a joint the
policy needs is refused with the missing names (:meth:`JointMap.indices`), before any motion.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np
import yaml

from acorn.errors import ConfigError
from acorn.task import JOINT_NAMES

#: Folder of the shipped joint maps (one YAML file each, named as the map).
SHIPPED_DIR: Final[Path] = Path(__file__).resolve().parent / "joint_maps"
#: Policy joints that are grippers (normalised 0 closed ... 1 open on the policy's side).
GRIPPER_JOINTS: Final[tuple[str, ...]] = tuple(name for name in JOINT_NAMES if name.endswith("_gripper"))


class JointMapError(ConfigError):
    """A joint map that cannot be used: a bad file, or a robot that lacks joints the policy needs."""


@dataclass(frozen=True)
class GripperMap:
    """A gripper's robot units at the policy's closed (0) and open (1); linear between and beyond."""

    closed: float
    open: float

    def __post_init__(self) -> None:
        if not (np.isfinite(self.closed) and np.isfinite(self.open)) or self.closed == self.open:
            raise JointMapError(f"a gripper needs two different finite values at closed and open, got {self}")

    def to_policy(self, value: np.ndarray | float) -> np.ndarray | float:
        """Robot units -> normalised (0 closed, 1 open)."""
        return (value - self.closed) / (self.open - self.closed)

    def velocity_to_policy(self, value: np.ndarray | float) -> np.ndarray | float:
        """Robot units per second -> normalised per second (the scale, no offset)."""
        return value / (self.open - self.closed)

    def to_robot(self, value: np.ndarray | float) -> np.ndarray | float:
        """Normalised -> robot units."""
        return self.closed + value * (self.open - self.closed)


@dataclass(frozen=True)
class JointMap:
    """Robot joint names of the 14 policy joints, and the grippers' unit conversion.

    Attributes:
        name: the map's name (its file's stem for a shipped one).
        robot_names: ``(14,)`` the robot's joint name of each policy joint, in JOINT_NAMES order.
        grippers: policy gripper joint -> its conversion; a gripper not listed is taken as is.
    """

    name: str
    robot_names: tuple[str, ...]
    grippers: Mapping[str, GripperMap]

    def __post_init__(self) -> None:
        if len(self.robot_names) != len(JOINT_NAMES):
            raise JointMapError(f"joint map {self.name}: {len(self.robot_names)} joints, the policy has {len(JOINT_NAMES)}")
        repeated = sorted({name for name in self.robot_names if self.robot_names.count(name) > 1})
        if repeated:
            raise JointMapError(f"joint map {self.name}: robot joint(s) {', '.join(repeated)} named for two policy joints")
        unknown = sorted(set(self.grippers) - set(GRIPPER_JOINTS))
        if unknown:
            raise JointMapError(
                f"joint map {self.name}: grippers: {', '.join(unknown)} are not gripper joints "
                f"(those are {', '.join(GRIPPER_JOINTS)})"
            )

    @classmethod
    def from_dict(cls, document: Any, where: str = "joint map") -> JointMap:
        """From the parsed YAML document (see the module docstring)."""
        if not isinstance(document, dict) or not isinstance(document.get("joints"), dict):
            raise JointMapError(f"{where}: expected a mapping with 'joints: {{policy joint: robot joint}}'")
        joints = document["joints"]
        unknown = sorted(set(joints) - set(JOINT_NAMES))
        missing = [name for name in JOINT_NAMES if name not in joints]
        if unknown or missing:
            raise JointMapError(
                f"{where}: joints must name each of the policy's 14 joints once"
                + (f"; missing: {', '.join(missing)}" if missing else "")
                + (f"; not policy joints: {', '.join(unknown)}" if unknown else "")
            )
        bad = [name for name in JOINT_NAMES if not isinstance(joints[name], str) or not joints[name].strip()]
        if bad:
            raise JointMapError(f"{where}: the robot joint of {', '.join(bad)} must be a non-empty name")
        grippers: dict[str, GripperMap] = {}
        for joint, values in (document.get("grippers") or {}).items():
            if not isinstance(values, dict) or set(values) != {"closed", "open"}:
                raise JointMapError(f"{where}: grippers: {joint} needs exactly 'closed' and 'open' (robot units)")
            try:
                grippers[str(joint)] = GripperMap(float(values["closed"]), float(values["open"]))
            except (TypeError, ValueError) as error:
                raise JointMapError(f"{where}: grippers: {joint}: {error}") from None
        name = str(document.get("name") or where)
        return cls(name, tuple(joints[n].strip() for n in JOINT_NAMES), grippers)

    def to_dict(self) -> dict[str, Any]:
        """The YAML document of this map (:meth:`from_dict` of it is an equal map; a bag's metadata
        holds it, so a robot run scores without the file)."""
        return {"name": self.name, "joints": dict(zip(JOINT_NAMES, self.robot_names, strict=True)),
                "grippers": {joint: {"closed": g.closed, "open": g.open} for joint, g in self.grippers.items()}}

    def indices(self, robot_names: Sequence[str]) -> np.ndarray:
        """``(14,)`` where each policy joint is in a JointState's ``name`` list.

        Raises:
            JointMapError: the robot lacks some of the joints, naming them and the map.
        """
        position = {name: index for index, name in enumerate(robot_names)}
        missing = [name for name in self.robot_names if name not in position]
        if missing:
            raise JointMapError(
                f"the robot's joint states lack {len(missing)} joint(s) the policy needs through joint map "
                f"{self.name}: {', '.join(missing)}; it has {', '.join(robot_names) or 'none'}. Use the map of "
                "this robot's naming (or write one: acorn/robot/joint_map.py says how)"
            )
        return np.array([position[name] for name in self.robot_names], dtype=np.int64)

    def to_policy(
        self, robot_names: Sequence[str], positions: Sequence[float] | np.ndarray, *, velocity: bool = False
    ) -> np.ndarray:
        """A JointState's ``(name, position)`` -> the policy's ``(14,)`` vector (grippers normalised;
        ``velocity``: the values are velocities, scaled without the offset)."""
        values = np.asarray(positions, dtype=np.float64)
        if values.shape != (len(robot_names),):
            raise JointMapError(f"joint states hold {len(robot_names)} names but {values.shape} values")
        vector: np.ndarray = values[self.indices(robot_names)]  # (14,)
        for joint, gripper in self.grippers.items():
            index = JOINT_NAMES.index(joint)
            vector[index] = gripper.velocity_to_policy(vector[index]) if velocity else gripper.to_policy(vector[index])
        return vector

    def to_robot(self, action: np.ndarray, *, velocity: bool = False) -> tuple[tuple[str, ...], np.ndarray]:
        """The policy's ``(..., 14)`` actions -> (robot joint names, ``(..., 14)`` robot positions;
        ``velocity``: velocities, scaled without the offset)."""
        values = np.array(action, dtype=np.float64)
        if values.shape[-1:] != (len(JOINT_NAMES),):
            raise JointMapError(f"actions must end in {len(JOINT_NAMES)} joints, got shape {values.shape}")
        for joint, gripper in self.grippers.items():
            index = JOINT_NAMES.index(joint)
            scale = gripper.open - gripper.closed
            values[..., index] = values[..., index] * scale if velocity else gripper.to_robot(values[..., index])
        return self.robot_names, values


def load_joint_map(spec: str | Path) -> JointMap:
    """A shipped map by name (``sim``, ``interbotix_aloha``) or a YAML file by path.

    Raises:
        JointMapError: no such map or file, or a file that is not a valid joint map.
    """
    text = str(spec)
    path = SHIPPED_DIR / f"{text}.yaml" if (SHIPPED_DIR / f"{text}.yaml").is_file() else Path(text)
    if not path.is_file():
        raise JointMapError(
            f"no joint map {text!r}: give a shipped one ({', '.join(shipped_joint_maps())}) or a YAML file's path"
        )
    try:
        document = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as error:
        raise JointMapError(f"joint map {path} cannot be read: {error}") from None
    return JointMap.from_dict(document, where=f"joint map {path}")


def shipped_joint_maps() -> tuple[str, ...]:
    """Names of the shipped joint maps."""
    return tuple(sorted(path.stem for path in SHIPPED_DIR.glob("*.yaml")))
