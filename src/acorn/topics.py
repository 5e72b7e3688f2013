"""Topic and service names of the stack, named once.

Nodes, the launcher, the recorder and the offline scorer all take names from here, so a bag
written by the monitor and read by ``acorn score`` agree by construction. Every message of one
control step carries the same sim-time stamp (``header.stamp``), which is also the bag's log time.
"""

from __future__ import annotations

from typing import Final

NAMESPACE: Final = "/acorn"

# sim_bridge_node publishes, once per control step:
CAMERA_IMAGE: Final = f"{NAMESPACE}/camera/top/image_raw"  # sensor_msgs/Image, rgb8
JOINT_STATES: Final = f"{NAMESPACE}/joint_states"  # sensor_msgs/JointState, 14 named joints
EE_POSES: Final = f"{NAMESPACE}/ee_poses"  # geometry_msgs/PoseArray, [left, right], world frame
SIM_STEP: Final = f"{NAMESPACE}/sim/step"  # diagnostic_msgs/DiagnosticArray: episode, step, reward
EPISODE_EVENTS: Final = f"{NAMESPACE}/sim/episode"  # diagnostic_msgs/DiagnosticArray: start/end
CLOCK: Final = "/clock"  # rosgraph_msgs/Clock, sim time
# sim_bridge_node subscribes to:
COMMAND: Final = f"{NAMESPACE}/command"  # sensor_msgs/JointState, 14 positions, stamp = obs stamp
# realtime: the noised plan the sim executes at its own 50 Hz (trajectory_msgs/JointTrajectory,
# stamp = the observation it was computed from, point k for step anchor + k). In real time the
# sim publishes COMMAND itself: the command it executed at each step (what bags score).
COMMAND_TRAJECTORY: Final = f"{NAMESPACE}/command/trajectory"
HALT: Final = f"{NAMESPACE}/safety/halt"  # std_msgs/String, reason; published by the monitor
# sim_bridge_node publishes in realtime, when the executed plan changes: step, anchor_step, jump, age_ms
CHUNK_SWITCH: Final = f"{NAMESPACE}/sim/chunk_switch"  # diagnostic_msgs/DiagnosticArray
# sim_bridge_node serves:
RESET_SERVICE: Final = f"{NAMESPACE}/sim/reset"

# acorn_policy_node publishes:
POLICY_ACTION: Final = f"{NAMESPACE}/policy/action"  # sensor_msgs/JointState, stamp = obs stamp
POLICY_CHUNK: Final = f"{NAMESPACE}/policy/chunk"  # trajectory_msgs/JointTrajectory
# realtime: the plan from each new chunk (ensembled with the older ones when ensembling), for
# steps anchor, anchor + 1, ...; the noise node perturbs it into COMMAND_TRAJECTORY.
POLICY_TRAJECTORY: Final = f"{NAMESPACE}/policy/trajectory"  # trajectory_msgs/JointTrajectory
POLICY_STATUS: Final = f"{NAMESPACE}/policy/status"  # diagnostic_msgs/DiagnosticArray

# noise_injector_node publishes (COMMAND above, and):
NOISE_EVENT: Final = f"{NAMESPACE}/noise/event"  # diagnostic_msgs/DiagnosticArray: activated, beta

# safety_monitor_node publishes:
SAFETY: Final = f"{NAMESPACE}/safety"  # diagnostic_msgs/DiagnosticArray, the live safety topic
DIAGNOSTICS: Final = "/diagnostics"  # diagnostic_msgs/DiagnosticArray, OK/WARN/ERROR/STALE

# Key names of the key/value payloads (diagnostic_msgs/DiagnosticArray, one DiagnosticStatus whose
# ``values`` hold these keys; numbers are written with ``repr`` so they round-trip exactly).
#
# Step semantics: the observation published at stamp t_k is the state *before* command k; the
# SIM_STEP message at t_k carries the reward of the transition into that state (0 at reset).
SIM_STEP_KEYS: Final = ("episode_id", "step", "reward", "success", "done")
EPISODE_EVENT_KEYS: Final = (
    "event",  # "start" or "end"
    "episode_id",
    "seed",
    "steps",
    "max_reward",
    "success",
    "reason",  # why it ended: "success", "step_limit", "halted: ...", "" at start
)
#: An end event also carries, per topic the sim published in the episode, ``sent:<topic>`` = the
#: messages it published there (re-sends included), which the recorder puts next to its own count.
SENT_KEY_PREFIX: Final = "sent:"
NOISE_EVENT_KEYS: Final = ("episode_id", "step", "preset", "p", "sigma", "activated", "beta")
CHUNK_SWITCH_KEYS: Final = ("episode_id", "step", "anchor_step", "jump", "age_ms")
POLICY_STATUS_KEYS: Final = (
    "inference_latency_ms",
    "observation_age_ms",
    "queue_depth",
    "stale_observations",
)
