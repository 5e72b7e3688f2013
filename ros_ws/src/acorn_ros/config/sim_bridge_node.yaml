# Parameters of sim_bridge_node (ros2 run acorn_ros sim_bridge_node --ros-args --params-file <this>), with their defaults.
# Generated from acorn.deploy.sim_stage.PARAMETERS by `python -m acorn_ros.tools.parameter_files`: edit the table, not this.
# The launcher (`acorn run`) passes this file first, then its own overrides.
/**/sim_bridge_node:
  ros__parameters:
    # ALOHA task (transfer_cube, insertion)
    task: transfer_cube
    # lockstep (one step per command) or realtime (50 Hz wall clock)
    mode: lockstep
    # seed of the next episode; each reset uses it, then increments it (may be set while the
    # node runs: ros2 param set)
    seed: 0
    # camera frame height [px]
    image_height: 480
    # camera frame width [px]
    image_width: 640
    # fast (no shadows/reflections) or original
    render_quality: fast
    # render and publish camera images
    publish_images: true
    # publish a camera frame on episode steps that are multiples of this (1: every step)
    image_period: 1
    # control steps after which an episode ends
    max_steps: 400
    # end an episode at the first step with reward 4
    end_on_success: true
    # lockstep: re-send the current observation after this many idle seconds
    resend_period: 0.25
    # realtime: control steps per wall-clock second [Hz]
    control_rate: 50.0
    # realtime: run the node under SCHED_FIFO at this priority, as a robot's controller runs (0:
    # normal scheduling); without the permission it warns and runs normally
    realtime_priority: 50
    # where camera frames are rendered: tick (in the control tick), or in real time off its
    # path, on a thread of the sim's own (thread) or in a process of its own that also publishes
    # them (process); a step's joint states go out at its tick, its frame, the same picture,
    # when rendered
    render: tick
    # realtime: Linux scheduling policy of the sim's work that can wait: its frame process
    # (render process) and, under normal scheduling, every thread but the control tick's (the
    # middleware's); idle (SCHED_IDLE, no privilege) never preempts the tick when it wakes (the
    # launcher gives it the other nodes' scheduler)
    background_scheduler: normal
    # realtime under normal scheduling: the CPU time slice [ms] the node asks Linux's fair
    # scheduler for (EEVDF, Linux 6.12+, 0.1..100), so a tick's work is not cut short for a task
    # that woke meanwhile; needs no privilege (0: the kernel's own)
    time_slice_ms: 0.0
    # realtime: a trajectory with more points than this is refused
    max_trajectory_points: 1000
    # stack: the stack's own topics (mode lockstep or realtime); ros2_control: only what a
    # ros2_control robot shows (joint states, a camera, a joint trajectory controller, a reset
    # service; acorn.robot.sim_robot)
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
    # frame of the end-effector poses
    frame_id: world
    # frame of the camera images
    camera_frame_id: top
