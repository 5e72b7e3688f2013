"""The sims stepped beside gym-aloha's own dm_control tasks (the equivalence checks of both tasks)."""

from __future__ import annotations


def step_beside_gym_aloha(sim, task_name: str, seed: int, box_pose, commands) -> tuple[list[int], list[int]]:  # noqa: ANN001
    """Reset ``sim`` and gym-aloha's own dm_control task of ``task_name`` (its objects at
    ``box_pose``) to ``seed``, step both with ``commands`` and assert bit-identical joint positions
    and velocities at every step and the whole qpos at the end; returns (ours, theirs) rewards."""
    import numpy as np
    from dm_control import mujoco as dm_mujoco
    from gym_aloha.tasks.sim import BOX_POSE, InsertionTask, TransferCubeTask

    from acorn.sim import task_spec

    physics = dm_mujoco.Physics.from_xml_path(str(task_spec(task_name).joint_model_xml))
    task = {"transfer_cube": TransferCubeTask, "insertion": InsertionTask}[task_name]()
    BOX_POSE[0] = box_pose
    with physics.reset_context():  # what gym-aloha's env.reset does, minus rendering
        task.initialize_episode(physics)
    sim.reset(seed)
    ours, theirs = [], []
    for command in commands:
        task.before_step(command, physics)
        for _ in range(10):  # dm_control's n_sub_steps for DT 0.02 / timestep 0.002
            physics.step()
        result = sim.step(command)
        np.testing.assert_array_equal(result.observation.qpos, task.get_qpos(physics))
        np.testing.assert_array_equal(result.observation.qvel, task.get_qvel(physics))
        ours.append(result.reward)
        theirs.append(task.get_reward(physics))
    np.testing.assert_array_equal(sim.data.qpos, physics.data.qpos)
    return ours, theirs
