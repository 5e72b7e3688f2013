"""Topic and service names of the stack, named once.

Nodes, the launcher, the recorder and the offline scorer all take names from here, so a bag
written by the monitor and read by ``acorn score`` agree by construction. Every message of one
control step carries the same sim-time stamp (``header.stamp``), which is also the bag's log time.

The names below are the stack's topics in its default namespace (``/acorn``). The nodes create
them relative to their own namespace (:func:`relative`), so ``-r __ns:=/r1`` (or the launch
file's and ``acorn run``'s ``namespace``) moves every topic of a stack to ``/r1/...`` and two
stacks share one ROS domain. A bag holds the names as they were on the wire; readers map them
back with :func:`namespace_of` and :func:`in_namespace`. ``/diagnostics`` stays global (ROS's
aggregator convention); the sim clock is per stack, since each stack's sim has its own time.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from typing import Final

from acorn.errors import ConfigError

NAMESPACE: Final = "/acorn"

# sim_bridge_node publishes, once per control step:
CAMERA_IMAGE: Final = f"{NAMESPACE}/camera/top/image_raw"  # sensor_msgs/Image, rgb8
JOINT_STATES: Final = f"{NAMESPACE}/joint_states"  # sensor_msgs/JointState, 14 named joints
EE_POSES: Final = f"{NAMESPACE}/ee_poses"  # geometry_msgs/PoseArray, [left, right], world frame
SIM_STEP: Final = f"{NAMESPACE}/sim/step"  # acorn_interfaces/SimStep: episode, step, reward
EPISODE_EVENTS: Final = f"{NAMESPACE}/sim/episode"  # acorn_interfaces/EpisodeEvent: start/end
CLOCK: Final = f"{NAMESPACE}/clock"  # rosgraph_msgs/Clock, this stack's sim time
#: The global clock a bag player publishes for tools that run on ``use_sim_time``.
ROS_CLOCK: Final = "/clock"
# sim_bridge_node subscribes to:
COMMAND: Final = f"{NAMESPACE}/command"  # sensor_msgs/JointState, 14 positions, stamp = obs stamp
# realtime: the noised plan the sim executes at its own 50 Hz (trajectory_msgs/JointTrajectory,
# stamp = the observation it was computed from, point k for step anchor + k). In real time the
# sim publishes COMMAND itself: the command it executed at each step (what bags score).
COMMAND_TRAJECTORY: Final = f"{NAMESPACE}/command/trajectory"
HALT: Final = f"{NAMESPACE}/safety/halt"  # std_msgs/String, reason; published by the monitor
# sim_bridge_node publishes in realtime, when the executed plan changes: step, anchor_step, jump, age_ms
CHUNK_SWITCH: Final = f"{NAMESPACE}/sim/chunk_switch"  # acorn_interfaces/ChunkSwitch
# sim_bridge_node serves:
RESET_SERVICE: Final = f"{NAMESPACE}/sim/reset"  # acorn_interfaces/srv/Reset: seed in, episode id and seed out

# acorn_policy_node publishes:
POLICY_ACTION: Final = f"{NAMESPACE}/policy/action"  # sensor_msgs/JointState, stamp = obs stamp
POLICY_CHUNK: Final = f"{NAMESPACE}/policy/chunk"  # trajectory_msgs/JointTrajectory
# realtime: the plan from each new chunk (ensembled with the older ones when ensembling), for
# steps anchor, anchor + 1, ...; the noise node perturbs it into COMMAND_TRAJECTORY.
POLICY_TRAJECTORY: Final = f"{NAMESPACE}/policy/trajectory"  # trajectory_msgs/JointTrajectory
POLICY_STATUS: Final = f"{NAMESPACE}/policy/status"  # acorn_interfaces/PolicyStatus

# noise_injector_node publishes (COMMAND above, and):
NOISE_EVENT: Final = f"{NAMESPACE}/noise/event"  # acorn_interfaces/NoiseEvent: activated, beta

# acorn_policy_node publishes in its robot mode (interface robot), where no sim topic exists: a
# run's start and end (acorn_interfaces/EpisodeEvent, as EPISODE_EVENTS; transient local), which
# the noise and monitor nodes follow as they follow the sim's episodes.
RUN_EVENTS: Final = f"{NAMESPACE}/run/events"

# safety_monitor_node publishes:
SAFETY: Final = f"{NAMESPACE}/safety"  # acorn_interfaces/SafetyTerms, the live safety topic
DIAGNOSTICS: Final = "/diagnostics"  # diagnostic_msgs/DiagnosticArray, OK/WARN/ERROR/STALE
#: acorn_interfaces/RecorderStatus: recording ready, or an episode's bag failed
RECORDER_STATUS: Final = f"{NAMESPACE}/monitor/recorder"

# The stack's own messages are acorn_interfaces types; :mod:`acorn.payloads` (SimStep, EpisodeEvent,
# NoiseEventMessage, ChunkSwitchMessage, PolicyStatus, RecorderStatus) parses their fields as
# key/values (acorn.interfaces.to_values), the form bags recorded before that package hold
# (diagnostic_msgs/DiagnosticArray, one DiagnosticStatus whose ``values`` hold the keys).
#
# Step semantics: the observation published at stamp t_k is the state *before* command k; the
# SIM_STEP message at t_k carries the reward of the transition into that state (0 at reset).
#: An end event also carries, per topic the sim published in the episode, ``sent:<topic>`` = the
#: messages it published there (re-sends included), which the recorder puts next to its own count.
SENT_KEY_PREFIX: Final = "sent:"
#: The recorder's per-topic count of messages it wrote into the bag (beside ``sent:``).
RECORDED_KEY_PREFIX: Final = "recorded:"


_NAME_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def normalize_namespace(namespace: str) -> str:
    """``"r1"``, ``"/r1"`` or ``"/r1/"`` → ``"/r1"`` (``"/"`` for the root namespace).

    Raises:
        ConfigError: not a ROS 2 namespace (tokens of letters, digits and ``_``, not starting
            with a digit, separated by ``/``).
    """
    tokens = [token for token in namespace.strip().split("/") if token]
    bad = [token for token in tokens if not _NAME_TOKEN.fullmatch(token)]
    if bad or "//" in namespace.strip().strip("/"):
        raise ConfigError(
            f"namespace {namespace!r} is not a ROS 2 namespace: use tokens of letters, digits and '_' "
            "that do not start with a digit, separated by '/' (e.g. 'acorn' or 'robots/r1')"
        )
    return "/" + "/".join(tokens)


def relative(name: str) -> str:
    """A stack topic as a node creates it: relative to its namespace (``joint_states``).

    Names outside the default namespace (``/diagnostics``) stay absolute.
    """
    prefix = NAMESPACE + "/"
    return name[len(prefix):] if name.startswith(prefix) else name


def in_namespace(name: str, namespace: str) -> str:
    """A stack topic's name in ``namespace``: ``in_namespace(JOINT_STATES, "r1") == "/r1/joint_states"``."""
    rel = relative(name)
    if rel.startswith("/"):
        return rel
    ns = normalize_namespace(namespace)
    return f"/{rel}" if ns == "/" else f"{ns}/{rel}"


def diagnostics_name(namespace: str) -> str:
    """What a stack's /diagnostics status names start with (``acorn`` in the default or the root
    namespace, ``r1`` in ``/r1``), so that several stacks on one /diagnostics are told apart."""
    return normalize_namespace(namespace).strip("/") or NAMESPACE.strip("/")


def namespace_of(names: Iterable[str]) -> str:
    """The namespace of a stack's topics (a bag's, a graph's), found from its sim-step topic.

    ``/acorn`` when none of the names is a sim-step topic (old bags, or no stack at all).
    """
    step = "/" + relative(SIM_STEP)
    found = sorted({name[: -len(step)] or "/" for name in names if name.endswith(step)})
    return found[0] if len(found) == 1 else NAMESPACE
