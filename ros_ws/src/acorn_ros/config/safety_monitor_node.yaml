# Parameters of safety_monitor_node (ros2 run acorn_ros safety_monitor_node --ros-args --params-file <this>), with their defaults.
# Generated from acorn.deploy.monitor_config.PARAMETERS by `python -m acorn_ros.tools.parameter_files`: edit the table, not this.
# The launcher (`acorn run`) passes this file first, then its own overrides.
/**/safety_monitor_node:
  ros__parameters:
    # training references file (acorn references); empty: AM-J/AM-E unavailable
    references: ''
    # a_t of the metrics: policy (POLICY_ACTION, default) or command (executed, noised)
    action_signal: policy
    # the stack's mode: realtime also waits for the plan and chunk-switch topics before
    # recording
    mode: lockstep
    # record every episode to an MCAP bag under bag_dir
    record: true
    # folder of the per-episode MCAP bags (empty: do not record)
    bag_dir: bags
    # free space [MiB] bag_dir must have before an episode (0: no check)
    expected_bag_mb: 20.0
    # raw | compressed | compressed:png | none (off), optionally ',every_nth:N' (or every_nth:N
    # alone)
    image_recording: raw
    # policy label for bag names and metadata (checkpoint or 'expert')
    policy_name: unknown
    # noise preset label for bag names and metadata
    noise_preset: unknown
    # ALOHA task (transfer_cube, insertion) the bags' metadata names
    task: transfer_cube
    # WARN when am_j_step exceeds this (action units); 0 disables it
    am_j_warn: 0.0
    # ERROR when am_j_step exceeds this (action units); 0 disables it
    am_j_error: 0.0
    # WARN when am_e_step exceeds this [m]; 0 disables it
    am_e_warn: 0.0
    # ERROR when am_e_step exceeds this [m]; 0 disables it
    am_e_error: 0.0
    # WARN when ||a_t - a_{t-1}|| exceeds this; 0 disables it
    chunk_jump_warn: 0.0
    # ERROR when ||a_t - a_{t-1}|| exceeds this; 0 disables it
    chunk_jump_error: 0.0
    # WARN when the policy's inference latency exceeds this [ms]; 0 disables it
    latency_warn_ms: 250.0
    # ERROR when the policy's inference latency exceeds this [ms]; 0 disables it
    latency_error_ms: 1000.0
    # WARN when the policy's observation age exceeds this [ms]; 0 disables it
    observation_age_warn_ms: 60.0
    # ERROR when the policy's observation age exceeds this [ms]; 0 disables it
    observation_age_error_ms: 200.0
    # publish HALT after halt_steps consecutive steps over halt_threshold
    halt_enabled: false
    # term the safety stop watches
    halt_metric: am_j_step
    # value halt_metric must exceed
    halt_threshold: 1.0
    # consecutive steps over the threshold before HALT
    halt_steps: 10
    # STALE on /diagnostics after this long without a step [s]
    stale_timeout: 1.0
    # period of /diagnostics [s]
    diagnostics_period: 0.5
    # seconds after an episode's end event before its bag is finalised
    close_grace: 0.5
    # stack: the stack's own topics; robot: runs from the policy's run events, the robot's joint
    # states, the policy's plans and the controller's trajectories (acorn.robot.run_monitor),
    # one bag per run
    interface: stack
    # robot: the robot's sensor_msgs/JointState topic
    robot_joint_state_topic: /joint_states
    # robot: the camera's sensor_msgs/Image topic (rgb8)
    robot_image_topic: /camera/top/image_raw
    # robot: the policy's plans before noise (JointTrajectory)
    plan_topic: /acorn/policy/trajectory
    # robot: the JointTrajectory topic of the robot's joint trajectory controller
    controller_topic: /arm_controller/joint_trajectory
    # robot: the robot's joint names and gripper units (a shipped map: sim, interbotix_aloha; or
    # a YAML file, acorn.robot.joint_map)
    joint_map: sim
    # robot: a step's terms are computed once a joint state this much newer has come [s] (a plan
    # arriving later than this after its stamp is counted late)
    settle: 0.2
    # nice value of the node's process (0..19; any process may lower its own priority: in real
    # time the sim's control tick is then served first when the cores are busy)
    nice: 0
    # Linux scheduling policy of the node's process: normal, or idle (SCHED_IDLE, needs no
    # privilege: in real time the sim's control tick preempts it at once when it wakes; it still
    # gets the CPU time the others leave)
    scheduler: normal
    # lockstep: finalise the ended episode's bag as soon as every message it sent is in, or once
    # nothing has arrived for this long [s] (close_grace stays the limit; 0: wait the whole
    # grace)
    close_quiet: 0.1
