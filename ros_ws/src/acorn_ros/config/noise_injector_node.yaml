# Parameters of noise_injector_node (ros2 run acorn_ros noise_injector_node --ros-args --params-file <this>), with their defaults.
# Generated from acorn.deploy.noise_stage.PARAMETERS by `python -m acorn_ros.tools.parameter_files`: edit the table, not this.
# The launcher (`acorn run`) passes this file first, then its own overrides.
/**/noise_injector_node:
  ros__parameters:
    # lockstep (per-step actions to COMMAND) or realtime (plans to COMMAND_TRAJECTORY)
    mode: lockstep
    # noise level: none, light, normal, heavy, custom
    preset: none
    # custom: activation probability per step in [0, 1]
    p: -1.0
    # custom: std of beta (a = (1 + beta) a_gt), >= 0
    sigma: -1.0
    # stack: the stack's own topics (mode lockstep or realtime); robot: the policy's plans from
    # plan_topic, perturbed, to controller_topic, runs from the policy's run events
    # (acorn.robot.run_noise)
    interface: stack
    # robot: the policy's plans before noise (JointTrajectory)
    plan_topic: /acorn/policy/trajectory
    # robot: the JointTrajectory topic of the robot's joint trajectory controller
    controller_topic: /arm_controller/joint_trajectory
    # robot: the robot's joint names and gripper units (a shipped map: sim, interbotix_aloha; or
    # a YAML file, acorn.robot.joint_map)
    joint_map: sim
    # nice value of the node's process (0..19; any process may lower its own priority: in real
    # time the sim's control tick is then served first when the cores are busy)
    nice: 0
    # Linux scheduling policy of the node's process: normal, or idle (SCHED_IDLE, needs no
    # privilege: in real time the sim's control tick preempts it at once when it wakes; it still
    # gets the CPU time the others leave)
    scheduler: normal
