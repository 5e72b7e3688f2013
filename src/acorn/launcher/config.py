"""What one ``acorn run`` starts: the run configuration and the node parameters derived from it.

Every node gets ``--ros-args --params-file <package config/<node>.yaml> --params-file <run.yaml>``:
the package's YAML defaults first (the same files the launch file uses), then the overrides
this module writes from the run configuration, so both paths share one set of defaults. The
command lines themselves are the ROS package's launcher (they need the installed package).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Final

import yaml

from acorn import topics
from acorn.deploy.modes import DEFAULT_RENDER, MODES, Mode, RenderPlace
from acorn.deploy.parameters import default_of, refusal_of
from acorn.deploy.policy_stage import PARAMETERS as POLICY_PARAMETERS
from acorn.deploy.recording import expected_bag_bytes
from acorn.deploy.scheduling import (
    BACKGROUND_NICENESS,
    BACKGROUND_SCHEDULER,
    DEFAULT_PRIORITY,
    MAX_NICENESS,
    SCHEDULER_PARAMETER,
    SCHEDULERS,
    TIME_SLICE_RANGE_MS,
    Scheduler,
)
from acorn.deploy.sim_stage import PARAMETERS as SIM_PARAMETERS
from acorn.deploy.sim_stage import SimStageConfig
from acorn.errors import ConfigError
from acorn.launcher.processes import DEFAULT_SESSIONS, SESSIONS, Sessions
from acorn.noise import NOISE_PRESETS, NoiseSpec
from acorn.task import DEFAULT_TASK, EPISODE_STEPS, IMAGE_SIZE, TASK_NAMES

#: The policy node's default lead when it asks for the next chunk (its margin_steps parameter).
POLICY_MARGIN_STEPS: Final[int] = default_of(POLICY_PARAMETERS, "margin_steps")
SIM_NODE: Final = "sim_bridge_node"
POLICY_NODE: Final = "acorn_policy_node"
NOISE_NODE: Final = "noise_injector_node"
MONITOR_NODE: Final = "safety_monitor_node"
NODES: Final[tuple[str, ...]] = (SIM_NODE, POLICY_NODE, NOISE_NODE, MONITOR_NODE)
#: ``--unprivileged`` (``acorn run``, ``acorn bench realtime``): the real-time settings that need no
#: privilege and brought the sim's tick p99 under normal scheduling closest to SCHED_FIFO's on a
#: 2-core machine (docs/results/realtime/README.md, "Without privileges"): RunConfig field -> value.
#: An option given on its own wins over its value here.
UNPRIVILEGED: Final = MappingProxyType(
    {"background_nice": MAX_NICENESS, "background_scheduler": "idle", "render": "process", "sessions": "shared"}
)


@dataclass(frozen=True)
class Option:
    """How a :class:`RunConfig` field is offered on the command line (``acorn run``, ``acorn eval``):
    its help, and where the default rule does not fit, its flag and metavar. The option's type and
    default are the field's (:mod:`acorn.launcher.options` builds the argparse options)."""

    help: str
    flag: str | None = None  # default: --<field name with dashes>, a trailing _s (seconds) dropped
    metavar: str | tuple[str, ...] | None = None


def _option(default: Any, help: str, **how: Any) -> Any:
    return field(default=default, metadata={"option": Option(help, **how)})


@dataclass(frozen=True)
class RunConfig:
    """One launcher run. Each field's meaning is its option's help (``acorn run --help`` shows them
    all, with the defaults written here); ``__post_init__`` validates them once, for every path
    that builds one (``acorn run``, the launch file, each sweep task)."""

    policy: str = _option("expert", "checkpoint folder (ours or LeRobot's) or 'expert'")
    task: str = _option(DEFAULT_TASK, f"ALOHA task: {' or '.join(TASK_NAMES)} (the sim's scene, the expert's "
                                      "script, the bags' metadata)")
    noise: str = _option("none", f"noise preset ({', '.join(NOISE_PRESETS)}) or a custom level p=P,sigma=S, "
                                 "e.g. p=0.25,sigma=0.05", metavar="LEVEL")
    episodes: int = _option(1, "number of episodes; episode i uses seed S+i")
    seed: int = _option(0, "seed of the first episode (>= 0)")
    mode: Mode = _option("lockstep", f"{' or '.join(MODES)}: lockstep is deterministic and as fast as the stack "
                                     "goes, realtime runs at 50 Hz on the wall clock")
    image_size: tuple[int, int] = _option(IMAGE_SIZE, "camera frame size [px]", metavar=("H", "W"))
    max_steps: int = _option(EPISODE_STEPS, "control steps per episode")
    record: bool = _option(True, "do not start the safety monitor (no bag)", flag="--no-record")
    bag_dir: Path = _option(Path("bags"), "where the monitor writes bags")
    references: Path | None = _option(None, "training references (acorn references) for the monitor's AM-J, AM-E "
                                            "and TDL; without them only SR, ACR and ACR-F are scored")
    domain_id: int | None = _option(None, "use this ROS domain as it is, without checking that it is free (to watch "
                                          "the run with your own tools); default: a free one is leased")
    startup_timeout_s: float = _option(60.0, "seconds the nodes may take to come up and discover each other")
    stall_timeout_s: float = _option(60.0, "an episode with no sim step for this many seconds is invalid")
    image_period: int | None = _option(None, "the sim renders a camera frame every N steps (default: in lockstep a "
                                             "chunking policy's n_action_steps, the only frames it looks at; else 1)")
    cpu_threads: int | None = _option(None, "threads of each node's torch/OpenMP/OpenBLAS (default: their own, one per "
                                            "core); stacks side by side should share the cores")
    namespace: str = _option(topics.NAMESPACE, "ROS namespace of the stack's nodes and topics; stacks in different "
                                               "namespaces can share a domain (--domain-id)")
    realtime_priority: int = _option(DEFAULT_PRIORITY, "real time: the sim's SCHED_FIFO priority, as a robot "
                                                       "controller's (0: normal scheduling; needs CAP_SYS_NICE, else "
                                                       "the sim warns and runs normally)", metavar="P")
    background_nice: int = _option(BACKGROUND_NICENESS, "real time: nice value of the policy, noise and monitor "
                                                        "nodes (0..19, needs no privilege; the sim stays at 0, so "
                                                        "its control tick is served first when the cores are "
                                                        "busy; 0: all equal)", metavar="N")
    background_scheduler: Scheduler = _option(
        BACKGROUND_SCHEDULER, "real time: Linux scheduling policy of the policy, noise and monitor nodes: normal, or "
                              "idle (SCHED_IDLE, needs no privilege: the sim's control tick preempts them at once when "
                              "it wakes; they still get the CPU time it leaves; the launcher's middleware threads "
                              "and bag read-back too)")
    time_slice_ms: float = _option(0.0, "real time under normal scheduling: the CPU time slice [ms] the sim asks "
                                        "Linux's fair scheduler for (Linux 6.12+, 0.1..100, no privilege), so a "
                                        "tick's work is not cut short for a task that woke meanwhile (0: the "
                                        "kernel's own)", metavar="MS")
    margin_steps: int = _option(POLICY_MARGIN_STEPS, "real time: the policy's extra steps of lead when it asks for "
                                                     "the next chunk, on top of its measured inference latency's p99 "
                                                     "(more: fewer missed steps when its inference is slowed, an "
                                                     "older observation behind each chunk)", metavar="N")
    sessions: Sessions = _option(DEFAULT_SESSIONS, "per-node: each node leads a session of its own (its own "
                                                   "autogroup, whose nice the node sets with background_nice); "
                                                   "shared: every node in the launcher's session, one autogroup, "
                                                   "where SCHED_IDLE counts: a waking task preempts an idle one only "
                                                   "inside its group")
    render: RenderPlace = _option(DEFAULT_RENDER, "where the sim renders camera frames: tick (in its control tick), or in real "
                                          "time off the tick's path, on a thread (thread) or in a process of their own "
                                          "that publishes them too (process); a step's joint states go out at the tick, "
                                          "its frame when rendered: the same picture")
    composed: bool = _option(False, "the fast path (lockstep): the sim, policy and noise nodes in one process on the "
                                    "lean executor with in-process hand-over (each still its own node, as ROS 2 "
                                    "composition does), the monitor in its own; the same bags, fewer wake-ups per step "
                                    "(default: a process per node on rclpy's executor)")

    @property
    def noise_spec(self) -> NoiseSpec:
        """The noise level ``noise`` names (:meth:`acorn.noise.NoiseSpec.from_text`)."""
        return NoiseSpec.from_text(self.noise)

    def __post_init__(self) -> None:
        object.__setattr__(self, "namespace", topics.normalize_namespace(self.namespace))
        if self.task not in TASK_NAMES:
            raise ConfigError(f"task must be one of {', '.join(TASK_NAMES)}, got {self.task!r}")
        if not self.policy.strip():
            raise ConfigError("policy must be a checkpoint folder or 'expert'")
        if self.policy != "expert" and not Path(self.policy).exists():
            raise ConfigError(f"policy checkpoint {self.policy!r} does not exist; give a checkpoint folder or 'expert'")
        if self.policy != "expert":
            from acorn.policy.config_files import check_policy_task

            check_policy_task(self.policy, self.task)
        NoiseSpec.from_text(self.noise)  # a preset name or p=P,sigma=S (ConfigError otherwise)
        if self.episodes < 1:
            raise ConfigError(f"episodes must be >= 1, got {self.episodes}")
        if self.seed < 0:
            raise ConfigError(f"seed must be >= 0, got {self.seed}")
        if self.mode not in MODES:
            raise ConfigError(f"mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        height, width = self.image_size
        if not (1 <= height <= 4096 and 1 <= width <= 4096):
            raise ConfigError(f"image size must be two sides in 1..4096 px, got {self.image_size}")
        if self.max_steps < 1:
            raise ConfigError(f"max_steps must be >= 1, got {self.max_steps}")
        if self.image_period is not None and (isinstance(self.image_period, bool) or self.image_period < 1):
            raise ConfigError(f"image_period must be a positive number of steps (or None: automatic), got {self.image_period}")
        if self.cpu_threads is not None and (isinstance(self.cpu_threads, bool) or self.cpu_threads < 1):
            raise ConfigError(f"cpu_threads must be a positive number of threads (or None: the libraries' default), got {self.cpu_threads}")
        if isinstance(self.realtime_priority, bool) or not 0 <= self.realtime_priority <= 99:
            raise ConfigError(
                f"realtime_priority must be a SCHED_FIFO priority 1..99 or 0 (normal scheduling), got {self.realtime_priority!r}"
            )
        if isinstance(self.background_nice, bool) or not 0 <= self.background_nice <= MAX_NICENESS:
            raise ConfigError(f"background_nice must be a nice value 0..{MAX_NICENESS}, got {self.background_nice!r}")
        if self.background_scheduler not in SCHEDULERS:
            raise ConfigError(f"background_scheduler must be one of {', '.join(SCHEDULERS)}, got {self.background_scheduler!r}")
        SimStageConfig(mode=self.mode, render=self.render)  # the sim's own checks of the pair
        if refusal_of(SIM_PARAMETERS, "time_slice_ms", self.time_slice_ms):
            low, high = TIME_SLICE_RANGE_MS
            raise ConfigError(f"time_slice_ms must be {low:g}..{high:g} ms or 0 (the kernel's own), got {self.time_slice_ms!r}")
        if refused := refusal_of(POLICY_PARAMETERS, "margin_steps", self.margin_steps):
            raise ConfigError(f"margin_steps must be a number of steps 0..1000, got {self.margin_steps!r} ({refused})")
        if self.sessions not in SESSIONS:
            raise ConfigError(f"sessions must be one of {', '.join(SESSIONS)}, got {self.sessions!r}")
        if self.domain_id is not None and not 0 <= self.domain_id <= 232:
            raise ConfigError(
                f"ROS domain id must be in 0..232, got {self.domain_id}; leave --domain-id out to lease a free one"
            )
        if self.references is not None and not Path(self.references).is_file():
            raise ConfigError(f"references file {self.references} does not exist (make one with `acorn references`)")
        if self.references is not None:
            from acorn.data.references import TrainingReferences

            made_for = TrainingReferences.task_of(self.references)  # ReferencesError for a file that is not ours
            if made_for != self.task:
                raise ConfigError(
                    f"references {self.references} are of task {made_for}, but this run is {self.task}; give "
                    f"references made from a {self.task} dataset (acorn references <its dataset> --out FILE)"
                )
        if self.composed and self.mode != "lockstep":
            raise ConfigError(
                "composed runs lockstep only: in real time the sim ticks under its own SCHED_FIFO priority and the "
                "policy infers in a worker thread, which one process would serialise (leave --composed out)"
            )

    @property
    def nodes(self) -> tuple[str, ...]:
        """The nodes this run starts."""
        return NODES if self.record else tuple(n for n in NODES if n != MONITOR_NODE)


def camera_image_period(config: RunConfig) -> int:
    """Every how many steps the sim renders a frame for ``config``'s run.

    In lockstep a chunking policy without temporal ensembling looks only at the frames of the
    steps it replans at (multiples of ``n_action_steps``, from the episode's step 0) and answers
    the others from the joint state alone, so rendering just those frames gives the same run at
    a fraction of the cost (rendering is most of a sim step on the CPU). Real time, ensembling
    and the scripted expert get every frame. An explicit ``config.image_period`` wins. A
    checkpoint whose config cannot be read gets every frame: the policy node then refuses it
    with its own error, as for any bad checkpoint.
    """
    if config.image_period is not None:
        return config.image_period
    if config.mode != "lockstep" or config.policy == "expert":
        return 1
    from acorn.errors import CheckpointError
    from acorn.policy.config_files import read_act_config

    try:
        return read_act_config(config.policy).n_action_steps  # 1 with ensembling (ACTConfig checks)
    except CheckpointError:
        return 1


def check_policy(config: RunConfig) -> None:
    """Refuse a checkpoint that would not load, before any node starts (the expert always loads).

    Raises:
        CheckpointError: naming what is wrong with the checkpoint.
    """
    if config.policy != "expert":
        from acorn.policy.config_files import check_checkpoint

        check_checkpoint(config.policy)


#: Environment variables that bound the threads of the nodes' numeric libraries.
THREAD_VARIABLES: Final[tuple[str, ...]] = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


#: Environment variables that make Fast DDS load a profile file (old and new names).
PROFILE_VARIABLES: Final[tuple[str, ...]] = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def with_stack_profile(env: dict[str, str]) -> dict[str, str]:
    """``env`` with the shipped Fast DDS profile (:data:`acorn.environment.FASTDDS_PROFILE`), unless
    the user chose a profile already."""
    from acorn.environment import FASTDDS_PROFILE

    if any(env.get(name) for name in PROFILE_VARIABLES):
        return dict(env)
    return profile_env(env, FASTDDS_PROFILE)


def node_process_env(base: dict[str, str], domain_id: int | None = None) -> dict[str, str]:
    """The environment of a node process: ``base``, the stack's defaults where ``base`` lacks them,
    unbuffered output (the launcher reads it for "ready"), the shipped Fast DDS profile unless one
    is chosen, and ``domain_id`` as ROS_DOMAIN_ID where given (else ``base``'s stands)."""
    from acorn.environment import DEFAULTS

    chosen = any(base.get(name) for name in PROFILE_VARIABLES)  # the user's profile, under either name
    env = {**{k: v for k, v in DEFAULTS.items() if not (chosen and k in PROFILE_VARIABLES)}, **base, "PYTHONUNBUFFERED": "1"}
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(domain_id)
    return with_stack_profile(env)


def profile_env(env: dict[str, str], profile: Path | None) -> dict[str, str]:
    """``env`` with the Fast DDS profile variables set to ``profile`` (or removed for None)."""
    result = dict(env)
    for name in PROFILE_VARIABLES:
        result.pop(name, None)
        if profile is not None:
            result[name] = str(profile)
    return result


def node_environment(config: RunConfig, env: dict[str, str]) -> dict[str, str]:
    """``env`` with the thread limits of ``config.cpu_threads`` (unchanged when it is None)."""
    if config.cpu_threads is None:
        return env
    return {**env, **dict.fromkeys(THREAD_VARIABLES, str(config.cpu_threads))}


def noise_parameters(spec: NoiseSpec) -> dict[str, object]:
    """The noise node's parameters for ``spec`` (``p`` and ``sigma`` only with preset ``custom``)."""
    if spec.name == NoiseSpec.CUSTOM:
        return {"preset": spec.name, "p": float(spec.p), "sigma": float(spec.sigma)}
    return {"preset": spec.name}


def policy_label(policy: str) -> str:
    """The label a bag records for ``policy``: a checkpoint folder as its absolute path, so the same
    checkpoint given relative in one run and absolute in another is one column of Table I."""
    path = Path(policy)
    return str(path.resolve()) if policy != "expert" and path.exists() else policy


def background_scheduling(config: RunConfig) -> dict[str, object]:
    """Real time: the ``nice`` and ``scheduler`` parameters of the nodes whose work can wait (policy,
    noise, monitor), where they differ from the nodes' defaults; lockstep: none (nothing waits on a clock)."""
    if config.mode != "realtime":
        return {}
    return {**({"nice": config.background_nice} if config.background_nice else {}),
            **({"scheduler": config.background_scheduler} if config.background_scheduler != SCHEDULER_PARAMETER.default else {})}


def sim_scheduling(config: RunConfig) -> dict[str, object]:
    """Real time: the sim's ``time_slice_ms`` and ``background_scheduler`` (the other nodes': the
    sim's own work that can wait, its middleware's threads and its frame process, waits as they
    do), where they differ from the sim's defaults."""
    if config.mode != "realtime":
        return {}
    return {**({"time_slice_ms": float(config.time_slice_ms)} if config.time_slice_ms else {}),
            **({"background_scheduler": config.background_scheduler}
               if config.background_scheduler != BACKGROUND_SCHEDULER else {})}


def node_parameters(config: RunConfig) -> dict[str, dict[str, object]]:
    """Per node, the parameters this run sets on top of the package defaults."""
    height, width = config.image_size
    parameters: dict[str, dict[str, object]] = {
        SIM_NODE: {
            "task": config.task,
            "mode": config.mode,
            "seed": config.seed,
            "image_height": height,
            "image_width": width,
            "max_steps": config.max_steps,
            "publish_images": True,
            "image_period": camera_image_period(config),
            "realtime_priority": config.realtime_priority,
            "render": config.render,
            **sim_scheduling(config),
        },
        POLICY_NODE: {
            "policy": config.policy,
            "task": config.task,
            "mode": config.mode,
            "image_height": height,
            "image_width": width,
        },
        NOISE_NODE: noise_parameters(config.noise_spec) | {"mode": config.mode},
    }
    background = background_scheduling(config)  # the sim runs its plan: the others need only keep one ahead
    parameters[POLICY_NODE].update(background)
    if config.mode == "realtime" and config.margin_steps != POLICY_MARGIN_STEPS:
        parameters[POLICY_NODE]["margin_steps"] = config.margin_steps
    parameters[NOISE_NODE].update(background)
    if config.cpu_threads is not None:
        parameters[POLICY_NODE]["torch_threads"] = config.cpu_threads
    elif config.mode == "realtime":
        # Two cores, four processes: torch's default (a thread per core) makes the inference
        # worker compete with the sim's control tick for both.
        parameters[POLICY_NODE]["torch_threads"] = 1
    if config.record:
        monitor: dict[str, object] = {
            "bag_dir": str(Path(config.bag_dir).resolve()),
            "policy_name": policy_label(config.policy),
            "noise_preset": config.noise_spec.label,
            "task": config.task,
            "mode": config.mode,
        }
        monitor["expected_bag_mb"] = expected_bag_bytes(
            image_size=config.image_size, max_steps=config.max_steps, image_period=camera_image_period(config)
        ) / 2**20
        if config.references is not None:
            monitor["references"] = str(Path(config.references).resolve())
        monitor.update(background)
        parameters[MONITOR_NODE] = monitor
    return parameters


def parameters_file_key(node: str) -> str:
    """The key of ``node``'s section in a parameters file: its name in any namespace.

    A plain ``node:`` key matches only the node in the root namespace.
    """
    return f"/**/{node}"


def write_parameters_file(config: RunConfig, path: Path) -> Path:
    """Write the run's overrides as one ROS 2 parameters file (all nodes) and return its path."""
    document = {
        parameters_file_key(node): {"ros__parameters": values} for node, values in node_parameters(config).items()
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    return path
