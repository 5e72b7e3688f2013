# Parameters of acorn_policy_node (ros2 run acorn_ros acorn_policy_node --ros-args --params-file <this>), with their defaults.
# Generated from acorn.deploy.policy_stage.PARAMETERS by `python -m acorn_ros.tools.parameter_files`: edit the table, not this.
# The launcher (`acorn run`) passes this file first, then its own overrides.
/**/acorn_policy_node:
  ros__parameters:
    # checkpoint folder (ours or LeRobot's) or 'expert'
    policy: expert
    # ALOHA task (transfer_cube, insertion): what the expert scripts
    task: transfer_cube
    # lockstep (synchronous, deterministic) or realtime (worker thread)
    mode: lockstep
    # camera image topic (sensor_msgs/Image, rgb8)
    image_topic: camera/top/image_raw
    # joint state topic (sensor_msgs/JointState, 14 joints)
    joint_state_topic: joint_states
    # expected camera frame height [px]
    image_height: 480
    # expected camera frame width [px]
    image_width: 640
    # realtime: observations older than this on the sim clock are not acted on [s]
    max_observation_age: 0.1
    # m of ACT's ensembling weights exp(-m i) (>= 0 turns ensembling on; < 0 keeps the
    # checkpoint's setting)
    temporal_ensemble_coeff: -1.0
    # torch device of the model: cpu, cuda, cuda:N (GPU N) or auto (cuda:0 when torch sees a
    # GPU, else cpu); a GPU torch does not see stops the node at start-up
    device: cpu
    # realtime: inference latency assumed until 10 are measured, and a floor for them [s] (sets
    # how early the next chunk is asked for; the warm-up's latency raises it)
    initial_latency: 0.2
    # realtime: extra steps of lead when asking for the next chunk
    margin_steps: 2
    # realtime: ask for the next chunk when this many planned steps are left (-1: automatic, the
    # p99 of the measured inference latency in steps + margin_steps)
    replan_threshold: -1
    # nice value of the node's process (0..19; any process may lower its own priority: in real
    # time the sim's control tick is then served first when the cores are busy)
    nice: 0
    # Linux scheduling policy of the node's process: normal, or idle (SCHED_IDLE, needs no
    # privilege: in real time the sim's control tick preempts it at once when it wakes; it still
    # gets the CPU time the others leave)
    scheduler: normal
    # torch intra-op threads (0: torch's default, one per core)
    torch_threads: 0
    # stack: the stack's own topics; robot: only a robot's standard interfaces (joint states, a
    # camera, a JointTrajectory controller; runs started and stopped by the ~/start_run and
    # ~/stop_run services; acorn.robot.policy_run)
    interface: stack
    # robot: the JointTrajectory topic of the robot's joint trajectory controller
    controller_topic: /arm_controller/joint_trajectory
    # robot: the robot's sensor_msgs/JointState topic
    robot_joint_state_topic: /joint_states
    # robot: the camera's sensor_msgs/Image topic (rgb8)
    robot_image_topic: /camera/top/image_raw
    # robot: the robot's joint names and gripper units (a shipped map: sim, interbotix_aloha; or
    # a YAML file, acorn.robot.joint_map)
    joint_map: sim
    # robot: a run's time limit [control steps of 20 ms]
    run_max_steps: 400
    # robot: largest joint deviation from the start pose a run starts at
    start_tolerance: 0.15
    # robot: steps after a chunk's observation when the next chunk is inferred (-1: adapted to
    # the measured latency, acorn.robot.policy_run)
    replan_steps: 25
    # robot, replan_steps -1: how many of a chunk's first points are executed
    execute_steps: 25
    # run one inference on a blank observation at start-up (the first torch call is ~10x
    # slower); its latency raises the realtime initial estimate (initial_latency) when longer
    warmup: true
