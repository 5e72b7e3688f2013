# Parameters of safety_monitor_node (ros2 run acorn_ros safety_monitor_node --ros-args --params-file ...).
# Every parameter is declared and validated by the node; see acorn_ros/safety_monitor_node.py.
/**/safety_monitor_node:
  ros__parameters:
    # Training references made by `acorn references`; empty: AM-J/AM-E/TDL unavailable (NaN).
    references: ""
    # a_t of the metrics: policy (POLICY_ACTION, the paper's agent action, default) or command
    # (the executed, noised COMMAND). Both streams are always recorded.
    action_signal: policy
    # One rosbag2 MCAP bag per episode: <bag_dir>/<policy>_<noise>_seed<seed>_ep<id>.
    mode: lockstep            # realtime: recording also waits for the plan and chunk-switch topics
    record: true
    bag_dir: bags
    # Free space [MiB] bag_dir must have before each episode (0: no check); the launcher sets it
    # from the image size and step limit (acorn.deploy.recording.expected_bag_bytes).
    expected_bag_mb: 20.0
    # raw | compressed | compressed:png | none, optionally ",every_nth:N". Raw rendered frames
    # compress to ~25-30 kB in zstd chunks: ~10-12 MB per 400-step episode (acorn.bag.images).
    image_recording: raw
    # Labels for bag names and metadata (the launcher sets them).
    policy_name: unknown
    noise_preset: unknown
    # WARN / ERROR thresholds; 0 disables one. AM-J in action units, AM-E in metres.
    am_j_warn: 0.0
    am_j_error: 0.0
    am_e_warn: 0.0
    am_e_error: 0.0
    chunk_jump_warn: 0.0
    chunk_jump_error: 0.0
    latency_warn_ms: 250.0
    latency_error_ms: 1000.0
    observation_age_warn_ms: 60.0
    observation_age_error_ms: 200.0
    # Opt-in safety stop: HALT after halt_steps consecutive steps with halt_metric > halt_threshold.
    halt_enabled: false
    halt_metric: am_j_step
    halt_threshold: 1.0
    halt_steps: 10
    # /diagnostics: STALE after stale_timeout s without a step; published every diagnostics_period s.
    stale_timeout: 1.0
    diagnostics_period: 0.5
    # Seconds after an episode's end event before its bag is finalised (late messages of the last step).
    close_grace: 0.5
    # Lockstep: finalise it as soon as every message the episode sent is in, or once nothing has
    # arrived for close_quiet s (the loop is still until the next reset); 0 turns both off and waits
    # the whole grace. Real time always waits the grace.
    close_quiet: 0.1
