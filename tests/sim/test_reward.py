import itertools

import mujoco
import numpy as np
import pytest

from acorn.sim import contact_stage
from acorn.sim.constants import CUBE_JOINT, LEFT_FINGER_GEOM, RIGHT_FINGER_GEOM


def reference_stage(touch_left: bool, touch_right: bool, touch_table: bool) -> int:
    """gym-aloha's TransferCubeTask.get_reward logic written out as a lookup."""
    if touch_left:
        return 3 if touch_table else 4
    if touch_right:
        return 1 if touch_table else 2
    return 0


@pytest.mark.parametrize(("left", "right", "table"), list(itertools.product([False, True], repeat=3)))
def test_contact_stage_matches_gym_aloha_for_every_contact_combination(left, right, table):
    assert contact_stage(touch_left=left, touch_right=right, touch_table=table) == reference_stage(
        left, right, table
    )


# Arm joint angles [rad] that put both grippers' fingers down at table height (fingers at
# about z = 0.023 m), used to build "touching the cube on the table" states.
FINGERS_ON_TABLE = [0.0, 0.4, 0.4, 0.0, 1.3, 0.0]
# Cube centre height [m] that presses the 2 cm half-size cube 1 mm into the table.
CUBE_ON_TABLE_Z = 0.019
# Cube centre height [m] that keeps it 1 cm above the table while it still overlaps the
# lowered fingers (their geom centres are at about z = 0.023 m).
CUBE_ABOVE_TABLE_Z = 0.03


def place_cube(sim, position) -> None:
    """Teleport the cube to ``position`` [m] and recompute contacts (mj_forward runs collision)."""
    joint = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_JOINT, CUBE_JOINT)
    address = sim.model.jnt_qposadr[joint]
    sim.data.qpos[address : address + 3] = position
    mujoco.mj_forward(sim.model, sim.data)


def lower_both_arms(sim) -> None:
    sim.data.qpos[0:6] = FINGERS_ON_TABLE
    sim.data.qpos[8:14] = FINGERS_ON_TABLE
    mujoco.mj_forward(sim.model, sim.data)


def geom_position(sim, name: str) -> np.ndarray:
    return sim.data.geom_xpos[mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_GEOM, name)].copy()


def test_cube_on_the_table_untouched_gives_stage_0(state_sim):
    state_sim.reset(seed=0)
    place_cube(state_sim, [0.1, 0.5, CUBE_ON_TABLE_Z])
    assert state_sim.reward() == 0


def test_cube_on_the_table_touched_by_the_right_finger_gives_stage_1(state_sim):
    state_sim.reset(seed=0)
    lower_both_arms(state_sim)
    finger = geom_position(state_sim, RIGHT_FINGER_GEOM)
    place_cube(state_sim, [finger[0], finger[1], CUBE_ON_TABLE_Z])
    assert state_sim.reward() == 1


def test_cube_in_the_air_at_the_right_finger_gives_stage_2(state_sim):
    state_sim.reset(seed=0)
    lower_both_arms(state_sim)
    finger = geom_position(state_sim, RIGHT_FINGER_GEOM)
    place_cube(state_sim, [finger[0], finger[1], CUBE_ABOVE_TABLE_Z])
    assert state_sim.reward() == 2


def test_cube_on_the_table_touched_by_the_left_finger_gives_stage_3(state_sim):
    state_sim.reset(seed=0)
    lower_both_arms(state_sim)
    finger = geom_position(state_sim, LEFT_FINGER_GEOM)
    place_cube(state_sim, [finger[0], finger[1], CUBE_ON_TABLE_Z])
    assert state_sim.reward() == 3


def test_cube_in_the_air_at_the_left_finger_gives_stage_4(state_sim):
    state_sim.reset(seed=0)
    lower_both_arms(state_sim)
    finger = geom_position(state_sim, LEFT_FINGER_GEOM)
    place_cube(state_sim, [finger[0], finger[1], CUBE_ABOVE_TABLE_Z])
    assert state_sim.reward() == 4


def test_cube_settling_on_the_table_during_steps_gives_stage_0(state_sim):
    observation = state_sim.reset(seed=0)
    hold = observation.qpos.copy()
    for _ in range(25):  # the cube starts 1 cm above the table and settles
        result = state_sim.step(hold)
    assert result.reward == 0
    assert result.observation.object_pose[2] < 0.021
