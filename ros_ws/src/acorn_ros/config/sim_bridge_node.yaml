# Parameters of sim_bridge_node (ros2 run acorn_ros sim_bridge_node --ros-args --params-file <this>).
# The launcher (`acorn run`) passes this file first, then its own overrides.
/**/sim_bridge_node:
  ros__parameters:
    mode: lockstep            # lockstep | realtime
    seed: 0                   # seed of the next episode; incremented by every reset
    image_height: 480         # [px]
    image_width: 640          # [px]
    render_quality: fast      # fast | original
    publish_images: true
    image_period: 1           # a camera frame on episode steps that are multiples of this
    max_steps: 400            # control steps (DT = 0.02 s) per episode
    end_on_success: true
    resend_period: 0.25       # lockstep: re-send the current observation after this idle time [s]
    control_rate: 50.0        # realtime: control steps per second [Hz]
    # realtime: SCHED_FIFO priority of the node (a robot controller's; 0: normal scheduling). Needs
    # CAP_SYS_NICE or an rtprio limit; without it the node warns and runs normally.
    realtime_priority: 50
    max_trajectory_points: 1000  # realtime: a trajectory with more points is refused whole
    frame_id: world
    camera_frame_id: top
