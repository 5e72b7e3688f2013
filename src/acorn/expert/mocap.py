"""gym-aloha's end-effector (mocap) models of both tasks, stepped on the plain mujoco API.

Each gripper_link is welded to a mocap body; setting a mocap pose drags the arm there through
the weld's constraint force, and the resulting joint angles are what the expert records. Only
the four finger joints have actuators.

Pitfall handled here. MuJoCo 3.x compiles each weld's relative pose (``eq_data[:, 3:10]``:
relpos xyz, relquat wxyz) from qpos0, where the mocap bodies sit 13.47 cm ahead of the gripper
frames and the right one is turned by 180 degrees about z relative to its gripper. gym-aloha
then starts the mocaps *at the gripper frames*, so the arms jump 13 cm at the first step, and
a caller that treats the mocap as the gripper is 13 cm off target. The original script's
waypoints, however, are written for that offset point (a tool-centre point between the
fingertips: "cube z - 1.5 cm" for the wrist frame would put the fingers 10 cm into the table;
measured with an all-identity relative pose and the stiff welds below: the wrist tracks its
waypoints to 0.5 mm, yet the replay never touches the cube with the right finger, reward 0
on seeds 0-4).

So the relative pose is rewritten deliberately after loading:
- relquat := identity, so a mocap orientation *is* the gripper frame's orientation (no hidden
  180 degree turn on the right arm);
- relpos := the compiled offset expressed in the gripper frame, (-0.1347, 0, 0.002) m for both
  arms, so the mocap is the tool-centre point (TCP) 13.47 cm ahead along the gripper's x axis;
- each mocap starts at its TCP's actual pose, so nothing jumps at the first step;
- the welds are stiffened (solimp 0.95 0.99, solref 5 ms instead of 0.25 0.25, 10 ms): the
  shipped soft welds lose 5 cm (max 13 cm) to the joints' friction loss and gravity, which
  makes the right gripper push the cube away instead of grasping it;
- a posture spring (``ROLL_STIFFNESS``, applied as a joint torque) pulls each forearm_roll
  towards 0. When the wrist angle passes 0, forearm_roll and wrist_rotate are collinear and the
  weld leaves their split free; without the spring the right arm drifted to roll = -pi,
  rotate = +pi on some seeds, +pi / -pi or 0 on others (measured on seeds 0-11), i.e. three
  unrelated joint-space demonstrations of one motion. With it the roll stays within 0.5 rad.
Measured over seeds 0-99 (``python -m acorn.expert.evaluate``): TCP error 1.4 mm mean; the
per-episode maximum is 1.1 cm median and 2.2 cm at the 99th percentile (a brief lag while the
right wrist passes its singularity near step 32), 5.5 cm on seed 70, where the two grippers' fingers touch at
the meeting point.
``tests/expert/test_mocap.py`` measures the TCP tracking error this gives, and the 13 cm error
of the unhandled model.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from acorn.errors import SimError
from acorn.sim.constants import (
    DT,
    EE_BODIES,
    PUPPET_GRIPPER_POSITION_CLOSE,
    START_ARM_POSE,
    joint_vector,
    unnormalize_gripper_position,
)
from acorn.sim.tasks import task_spec
from acorn.task import DEFAULT_TASK

# eq_data layout of a weld: anchor (0:3), relpos (3:6), relquat (6:10), torquescale (10).
# relpos / relquat are body2's (the gripper's) pose in body1's (the mocap's) frame.
_RELPOS = slice(3, 6)
_RELQUAT = slice(6, 10)
#: Weld impedance (d0, dwidth, width [m]) and reference (timeconst [s], dampratio) used instead of
#: the model's soft "0.25 0.25 0.001" / "0.01 1"; timeconst stays above 2x the 2 ms timestep.
WELD_SOLIMP = (0.95, 0.99, 0.001)
WELD_SOLREF = (0.005, 1.0)
#: Stiffness [N m / rad] of the posture spring on each forearm_roll joint (towards 0 rad).
ROLL_STIFFNESS = 100.0
#: Joints that get the posture spring.
_ROLL_JOINTS = ("vx300s_left/forearm_roll", "vx300s_right/forearm_roll")


def _tool_frame_relpose(eq_data: np.ndarray) -> np.ndarray:
    """Rewrite compiled weld rows in place to (relpos in the gripper frame, identity relquat).

    Returns ``(2, 3)``: the TCP position in each gripper frame [m] (minus the new relpos).
    """
    offsets = np.zeros((eq_data.shape[0], 3))
    for row, weld in enumerate(eq_data):
        inverse = np.zeros(4)
        mujoco.mju_negQuat(inverse, weld[_RELQUAT])
        gripper_p_mocap_offset = np.zeros(3)
        mujoco.mju_rotVecQuat(gripper_p_mocap_offset, weld[_RELPOS], inverse)  # relpos in gripper axes
        weld[_RELPOS] = gripper_p_mocap_offset
        weld[_RELQUAT] = [1.0, 0.0, 0.0, 0.0]
        offsets[row] = -gripper_p_mocap_offset
    return offsets


@dataclass(frozen=True)
class GripperPose:
    """World pose of a gripper's TCP frame: position [m] and wxyz quaternion."""

    xyz: np.ndarray
    quat: np.ndarray


class MocapAloha:
    """A task's mocap model driven at the grippers' TCPs; ``reset(object_pose)`` then ``step(...)``."""

    def __init__(self, task: str = DEFAULT_TASK, *, rewrite_weld_relpose: bool = True) -> None:
        """``rewrite_weld_relpose=False`` keeps the shipped welds as compiled (only to show the
        pitfall; the TCP is then the gripper_link origin, as a naive caller would assume)."""
        self.task = task_spec(task)
        xml = self.task.mocap_model_xml
        self.model = mujoco.MjModel.from_xml_path(str(xml))
        self.data = mujoco.MjData(self.model)
        if self.model.neq != 2 or self.model.nu != 4 or self.model.nmocap != 2:
            raise SimError(f"unexpected mocap model {xml}: neq={self.model.neq}, nu={self.model.nu}")
        if rewrite_weld_relpose:
            #: (2, 3) TCP position in each gripper frame [m], rows in eq order.
            self.tcp_offsets = _tool_frame_relpose(self.model.eq_data)
            self.model.eq_solimp[:, :3] = WELD_SOLIMP
            self.model.eq_solref[:] = WELD_SOLREF
        else:
            self.tcp_offsets = np.zeros((self.model.neq, 3))
        self.n_substeps = int(round(DT / self.model.opt.timestep))
        self._gripper_ids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name) for name in EE_BODIES]
        # mocap index of each weld's mocap body, ordered [left, right] like EE_BODIES.
        self._mocap_index = []
        self._tcp = []
        for gripper_id in self._gripper_ids:
            weld = int(np.flatnonzero(self.model.eq_obj2id == gripper_id)[0])
            self._mocap_index.append(int(self.model.body_mocapid[self.model.eq_obj1id[weld]]))
            self._tcp.append(self.tcp_offsets[weld].copy())
        roll_joints = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, name) for name in _ROLL_JOINTS]
        self._roll_qpos = self.model.jnt_qposadr[roll_joints]
        self._roll_dof = self.model.jnt_dofadr[roll_joints]
        self._roll_stiffness = ROLL_STIFFNESS if rewrite_weld_relpose else 0.0
        self._object_qpos = self.task.object_qpos(self.model)

    def reset(self, object_pose: np.ndarray) -> tuple[GripperPose, GripperPose]:
        """Start pose, objects at ``object_pose`` (7 per object), grippers closed, mocaps on the grippers.

        Returns the [left, right] TCP poses the mocaps start at.
        """
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:16] = START_ARM_POSE
        self._object_qpos.place(self.data.qpos, object_pose)
        close = PUPPET_GRIPPER_POSITION_CLOSE
        self.data.ctrl[:] = [close, -close, close, -close]
        mujoco.mj_kinematics(self.model, self.data)  # gripper frames for the start qpos
        poses = self.tcp_poses()
        for pose, index in zip(poses, self._mocap_index, strict=True):
            self.data.mocap_pos[index] = pose.xyz
            self.data.mocap_quat[index] = pose.quat
        mujoco.mj_forward(self.model, self.data)
        return poses

    def tcp_poses(self) -> tuple[GripperPose, GripperPose]:
        """Current [left, right] TCP world poses (as of the last kinematics pass).

        A TCP has its gripper_link's orientation and sits at ``tcp_offsets`` in that frame.
        """
        poses = []
        for body, offset in zip(self._gripper_ids, self._tcp, strict=True):
            world_offset = np.zeros(3)
            mujoco.mju_rotVecQuat(world_offset, offset, self.data.xquat[body])
            poses.append(GripperPose(self.data.xpos[body] + world_offset, self.data.xquat[body].copy()))
        return poses[0], poses[1]

    def step(self, targets: tuple[GripperPose, GripperPose], grippers: tuple[float, float]) -> None:
        """One control step: mocaps to ``targets`` [left, right], fingers to normalised ``grippers``.

        Like the joint sim, each substep is ``mj_step2`` then ``mj_step1``, so positions,
        contacts and frames are current when this returns.
        """
        for target, index in zip(targets, self._mocap_index, strict=True):
            self.data.mocap_pos[index] = target.xyz
            self.data.mocap_quat[index] = target.quat
        left = unnormalize_gripper_position(grippers[0])
        right = unnormalize_gripper_position(grippers[1])
        self.data.ctrl[:] = [left, -left, right, -right]
        for _ in range(self.n_substeps):
            # The spring torque enters mj_step2's force balance through qfrc_applied.
            self.data.qfrc_applied[self._roll_dof] = -self._roll_stiffness * self.data.qpos[self._roll_qpos]
            mujoco.mj_step2(self.model, self.data)
            mujoco.mj_step1(self.model, self.data)

    def joint_positions(self) -> np.ndarray:
        """``(14,)`` arm joints [rad] and normalised measured gripper positions, JOINT_NAMES order."""
        return joint_vector(self.data.qpos)

    def object_pose(self) -> np.ndarray:
        """The objects' poses, 7 each: position [m] and wxyz quaternion."""
        return self._object_qpos.pose(self.data.qpos)
