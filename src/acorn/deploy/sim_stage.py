# Over 400 lines: the sim stage's whole protocol (episodes, lockstep, real-time plans, frames off the tick, the
# end counters) in one class, as the node's docstring points here for it.
"""The sim stage: what sim_bridge_node does, without ROS.

Per control step it hands out one observation with its sim-time stamp t = n * DT (n counts the
observations since the stage started, from 1, monotonic across episodes) and its SIM_STEP
payload (episode id, step, reward of the transition into this observation, success, done,
image: whether a camera frame goes with it); the node publishes them as ``/clock``, SIM_STEP,
EE_POSES, JOINT_STATES and CAMERA_IMAGE. A frame comes on the episode steps that are multiples
of the sim's ``image_period`` (the lockstep launcher sets it to a chunking policy's
``n_action_steps``, the only steps whose frame such a policy looks at). Episode start and end are
:class:`acorn.payloads.EpisodeEvent` payloads; an end also carries the episode's counters, the
tick periods and, per topic, the messages sent (``sent:<topic>``, re-sends included).

Commands (14 positions, stamp = the observation answered):

- ``lockstep``: the sim advances exactly one step per command stamped with the current
  observation's stamp; other stamps are counted as stale and ignored. While waiting, the current
  observation is re-sent every ``resend_period`` seconds, so a late subscriber or a lost
  best-effort image never deadlocks the loop.
- ``realtime``: the sim executes streamed plans on its own wall-clock tick
  (:class:`acorn.deploy.trajectory.TrajectoryExecutor`, stamp = the observation a plan was
  computed from, point k for step anchor + k). At step n it runs the point for n of the newest
  plan that covers n; a step none covers is missed (the last command is held and counted). A plan
  is accepted or refused whole (see TrajectoryExecutor); refusals are logged with the reason and
  counted, the last valid plan keeps running. The executed command of each step goes out
  (stamped with the observation it is applied to), and each change of the executing plan as a
  :class:`acorn.payloads.ChunkSwitchMessage`. The episode's clock starts with its first accepted
  plan (a robot waits at its start pose for its first trajectory): until then the reset
  observation is re-sent every ``resend_period`` s, as in lockstep, and no step is taken or
  missed.

With ``render`` ``thread`` or ``process`` (real time only) a step's frame is rendered off the
tick's path: on a :class:`acorn.sim.frames.FrameThread`, then sent after the step's other topics
with the same stamp through :meth:`SimOutputs.frame`; or in a child process
(:class:`acorn.sim.frame_process.FrameProcess`) that renders and sends it itself with the
deliverer the node names (its camera publisher), so nothing of a frame runs in the tick's
interpreter. A frame still waiting when the next is due is dropped (``dropped_frames`` in the
episode's end counters). The episode's end waits for its last frame.

A refused command (wrong length or names, NaN/Inf, outside the joint limits) is logged with its
reason and counted; the last valid command is executed instead (lockstep: the step still
happens, so the loop cannot stall). A halt holds the position and ends the episode as failed with
the reason. :meth:`SimStage.reset` starts an episode from a seed.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any, Protocol

import numpy as np

from acorn import topics
from acorn.deploy.modes import DEFAULT_RENDER, MODES, RENDER_PLACES, RenderPlace
from acorn.deploy.parameters import ParameterSpec, default_of, in_range, one_of, zero_or
from acorn.deploy.scheduling import (
    BACKGROUND_SCHEDULER,
    DEFAULT_PRIORITY,
    MAX_NICENESS,
    SCHEDULERS,
    TIME_SLICE_RANGE_MS,
    Scheduler,
    current_priority,
    use_background_thread,
)
from acorn.deploy.stage_log import Log, Throttle
from acorn.deploy.trajectory import TrajectoryExecutor, TrajectoryRefused
from acorn.errors import ConfigError
from acorn.payloads import RESET_REASON, ChunkSwitchMessage, EpisodeEvent, SimStep
from acorn.robot.parameters import robot_parameters
from acorn.sim import JOINT_NAMES, AlohaSim, Observation, validate_command
from acorn.sim.config import RENDER_QUALITIES
from acorn.sim.constants import DT_NS
from acorn.sim.frame_process import FrameProcess
from acorn.sim.frames import Frames, FrameThread
from acorn.task import DEFAULT_TASK, EPISODE_STEPS, IMAGE_HEIGHT, IMAGE_WIDTH, TASK_NAMES

#: sim_bridge_node's parameters.
PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("task", DEFAULT_TASK, f"ALOHA task ({', '.join(TASK_NAMES)})", one_of(*TASK_NAMES)),
    ParameterSpec("mode", "lockstep", "lockstep (one step per command) or realtime (50 Hz wall clock)", one_of(*MODES)),
    ParameterSpec(
        "seed", 0, "seed of the next episode; each reset uses it, then increments it",
        in_range(0, 2**31 - 1, integer=True), read_only=False,
    ),
    ParameterSpec("image_height", IMAGE_HEIGHT, "camera frame height [px]", in_range(1, 4096, integer=True)),
    ParameterSpec("image_width", IMAGE_WIDTH, "camera frame width [px]", in_range(1, 4096, integer=True)),
    ParameterSpec("render_quality", "fast", "fast (no shadows/reflections) or original", one_of(*RENDER_QUALITIES)),
    ParameterSpec("publish_images", True, "render and publish camera images"),
    ParameterSpec(
        "image_period", 1, "publish a camera frame on episode steps that are multiples of this (1: every step)",
        in_range(1, 10**6, integer=True),
    ),
    ParameterSpec("max_steps", EPISODE_STEPS, "control steps after which an episode ends", in_range(1, 10**7, integer=True)),
    ParameterSpec("end_on_success", True, "end an episode at the first step with reward 4"),
    ParameterSpec(
        "resend_period", 0.25, "lockstep: re-send the current observation after this many idle seconds",
        in_range(0.01, 60.0),
    ),
    ParameterSpec("control_rate", 50.0, "realtime: control steps per wall-clock second [Hz]", in_range(1.0, 1000.0)),
    ParameterSpec(
        "realtime_priority", DEFAULT_PRIORITY,
        "realtime: run the node under SCHED_FIFO at this priority, as a robot's controller runs (0: normal "
        "scheduling); without the permission it warns and runs normally",
        in_range(0, 99, integer=True),
    ),
    ParameterSpec(
        "render", DEFAULT_RENDER,
        "where camera frames are rendered: tick (in the control tick), or in real time off its path, on a "
        "thread of the sim's own (thread) or in a process of its own that also publishes them (process); a "
        "step's joint states go out at its tick, its frame, the same picture, when rendered",
        one_of(*RENDER_PLACES),
    ),
    ParameterSpec(
        "background_scheduler", BACKGROUND_SCHEDULER,
        "realtime: Linux scheduling policy of the sim's work that can wait: its frame process (render process) "
        "and, under normal scheduling, every thread but the control tick's (the middleware's); idle (SCHED_IDLE, "
        "no privilege) never preempts the tick when it wakes (the launcher gives it the other nodes' scheduler)",
        one_of(*SCHEDULERS),
    ),
    ParameterSpec(
        "time_slice_ms", 0.0,
        "realtime under normal scheduling: the CPU time slice [ms] the node asks Linux's fair scheduler for "
        f"(EEVDF, Linux 6.12+, {TIME_SLICE_RANGE_MS[0]:g}..{TIME_SLICE_RANGE_MS[1]:g}), so a tick's work is not "
        "cut short for a task that woke meanwhile; needs no privilege (0: the kernel's own)",
        zero_or(in_range(*TIME_SLICE_RANGE_MS)),
    ),
    ParameterSpec(
        "max_trajectory_points", 1000, "realtime: a trajectory with more points than this is refused",
        in_range(1, 10**6, integer=True),
    ),
    ParameterSpec(
        "interface", "stack",
        "stack: the stack's own topics (mode lockstep or realtime); ros2_control: only what a ros2_control robot "
        "shows (joint states, a camera, a joint trajectory controller, a reset service; acorn.robot.sim_robot)",
        one_of("stack", "ros2_control"),
    ),
    *robot_parameters("controller_topic", "robot_joint_state_topic", "robot_image_topic", "joint_map"),
    ParameterSpec("frame_id", "world", "frame of the end-effector poses"),
    ParameterSpec("camera_frame_id", "top", "frame of the camera images"),
)

#: The topics of one observation (a frame only on the steps that have one).
OBSERVATION_TOPICS = (topics.CLOCK, topics.SIM_STEP, topics.EE_POSES, topics.JOINT_STATES)


def stamp_ns_of_tick(tick: int) -> int:
    """Sim-time stamp [ns] of control tick ``tick`` (t = tick * DT)."""
    return int(tick) * DT_NS


def _percentile_ms(periods_s: Sequence[float], q: float) -> float:
    return float(np.percentile(np.asarray(periods_s) * 1e3, q)) if periods_s else 0.0


class SimOutputs(Protocol):
    """Where the sim stage's results go."""

    def observation(self, stamp_ns: int, observation: Observation, step: SimStep) -> None:
        """A new observation (its frame, if any, in ``observation.image``)."""

    def resend(self) -> None:
        """The current observation again, as it went out."""

    def episode_event(self, stamp_ns: int, values: dict[str, object]) -> None:
        """An episode's start or end: :class:`EpisodeEvent` values (an end adds its counters)."""

    def executed(self, stamp_ns: int, command: np.ndarray) -> None:
        """Real time: the command executed at the step of the observation stamped ``stamp_ns``."""

    def chunk_switch(self, stamp_ns: int, switch: ChunkSwitchMessage) -> None:
        """Real time: the executed plan changed."""

    def frame(self, stamp_ns: int, image: np.ndarray) -> None:
        """Real time with ``render`` ``thread``: the frame of the observation stamped ``stamp_ns``
        (called on the frame thread)."""


@dataclass(frozen=True)
class SimStageConfig:
    """The stage's protocol settings (the node's parameters of the same names)."""

    mode: str = default_of(PARAMETERS, "mode")
    resend_period_s: float = default_of(PARAMETERS, "resend_period")
    max_trajectory_points: int = default_of(PARAMETERS, "max_trajectory_points")
    render: RenderPlace = default_of(PARAMETERS, "render")
    background_scheduler: Scheduler = default_of(PARAMETERS, "background_scheduler")

    def __post_init__(self) -> None:
        if self.render not in RENDER_PLACES:
            raise ConfigError(f"render must be one of {', '.join(RENDER_PLACES)}; got {self.render!r}")
        if self.background_scheduler not in SCHEDULERS:
            raise ConfigError(f"background_scheduler must be one of {', '.join(SCHEDULERS)}; got {self.background_scheduler!r}")
        if self.render != "tick" and self.mode != "realtime":
            raise ConfigError(f"render {self.render} is for mode realtime (mode is {self.mode}): in lockstep the "
                              "policy waits for every frame anyway; set render tick")


class SimStage:
    """See the module docstring."""

    def __init__(
        self, sim: AlohaSim, config: SimStageConfig, outputs: SimOutputs, log: Log, *,
        wire: Mapping[str, str] | None = None, clock: Callable[[], float] = time.monotonic,
        frame_deliverer: Callable[[], tuple[str, dict[str, Any]]] | None = None,
    ) -> None:
        """``frame_deliverer`` (for ``render`` ``process``): the child's deliverer, ``("module:function",
        keyword arguments)``, asked for when the child is started (at the first reset)."""
        if config.render == "process" and frame_deliverer is None:
            raise ConfigError("render process needs a deliverer for the frame process (sim_bridge_node gives its "
                              "camera publisher); use render thread or tick without one")
        self.sim = sim
        self.config = config
        self._outputs = outputs
        self._log = log
        self._throttle = Throttle()
        self._clock = clock
        self._realtime = config.mode == "realtime"
        self._wire = dict(wire or {})  # canonical -> name on the wire (the sent counts' keys)
        self.plans = TrajectoryExecutor(max_points=config.max_trajectory_points)
        self._tick = 0  # observations published so far; the next one gets tick + 1
        self.episode_id = -1
        self._episode_seed = -1
        self.running = False
        self.stamp_ns = 0  # stamp of the current observation
        self._held = np.zeros(len(JOINT_NAMES))  # last valid command (14,)
        self._max_reward = 0
        self._last_topics: list[str] = []  # the current observation's topics (re-sends count them)
        self._last_publish = clock()
        # Wall-clock instant each command of the episode was applied [s] (before the physics step and
        # the render that follows it); real time counts from its first plan, not from the reset.
        self._step_times: list[float] = []
        self._waits: list[float] = []  # lockstep: observation published -> its command arrived [s]
        self._computes: list[float] = []  # sim step + render + publish of each step [s]
        self.counters = {"rejected_commands": 0, "stale_commands": 0, "missed_commands": 0, "resends": 0}
        self._sent: dict[str, int] = {}  # topic -> messages published in the episode (for the recorder's check)
        self._episode_start_wall = 0.0
        self._awaiting_plan = False  # realtime: the episode's clock waits for its first plan
        self.last_refusal: str | None = None  # why the newest lockstep command was refused (None: taken)
        self._sent_lock = threading.Lock()  # the frame thread counts what it sends too
        self._frame_deliverer = frame_deliverer
        self._frames: Frames | None = None  # made at the first reset: after the node set its scheduling

    # -- episodes ---------------------------------------------------------------------------

    def reset(self, seed: int) -> int:
        """End a running episode (reason ``reset``), start one from ``seed``; the new episode's id."""
        if self.running:
            self._end_episode(success=False, reason=RESET_REASON)
        if self.config.render != "tick" and self._frames is None:
            self._frames = self._start_frames()
        if self._frames is None:
            observation = self.sim.reset(seed)
        else:
            observation = self.sim.reset(seed, render=False)
            if self.sim.renders_step(0):  # this frame is re-sent until the first plan: it goes with the rest
                observation = replace(observation, image=self._frames.render(self.sim.frame_state()))
        self.episode_id += 1
        self._episode_seed = seed
        self.running = True
        self._max_reward = 0
        self._held = observation.qpos.copy()  # holding the start pose until a command arrives
        self.counters = dict.fromkeys(self.counters, 0)
        if self._frames is not None:
            self._frames.take_dropped()  # each episode counts its own
            self.counters["dropped_frames"] = 0
        with self._sent_lock:
            self._sent = {}
        now = self._clock()
        self._step_times = [] if self._realtime else [now]
        self._waits, self._computes = [], []
        self._episode_start_wall = now
        self._tick += 1
        self.stamp_ns = stamp_ns_of_tick(self._tick)
        self.plans.reset(start_ns=self.stamp_ns, hold=self._held)
        self._awaiting_plan = self._realtime
        self._event("start", reason="")
        self._observation(observation, reward=0, success=False, done=False)
        self._log("info", f"episode {self.episode_id} started, seed {seed}")
        return self.episode_id

    def _end_episode(self, *, success: bool, reason: str) -> None:
        self.running = False
        if self._frames is not None:  # the last frame out and counted before the end's counts
            self._frames.drain()
            self.counters["dropped_frames"] = self._frames.take_dropped()
        missed = (self.plans.counters if self._realtime else self.counters)["missed_commands"]
        self._event("end", reason=reason, success=success)
        self._log("info", f"episode {self.episode_id} ended after {self.sim.episode_step} steps: {reason} "
                          f"(max reward {self._max_reward}, {self.counters['rejected_commands']} rejected, "
                          f"{missed} missed commands)")

    def _event(self, event: str, *, reason: str, success: bool = False) -> None:
        values = EpisodeEvent(
            event=event, episode_id=self.episode_id, seed=self._episode_seed, steps=self.sim.episode_step,
            max_reward=self._max_reward, success=success, reason=reason,
        ).values()
        if event == "end":
            periods = np.diff(self._step_times).tolist() if len(self._step_times) > 1 else []
            values.update(self.counters)
            with self._sent_lock:
                values.update({f"{topics.SENT_KEY_PREFIX}{topic}": count for topic, count in self._sent.items()})
            if self._realtime:
                values.update(self.plans.counters)  # missed_commands: steps no trajectory covered
                values.update(self.plans.switch_age_summary())
            values["wall_time_s"] = self._clock() - self._episode_start_wall
            values["sched_priority"] = current_priority()  # 0: normal scheduling
            values["period_p50_ms"] = _percentile_ms(periods, 50)
            values["period_p99_ms"] = _percentile_ms(periods, 99)
            values["period_max_ms"] = max(periods, default=0.0) * 1e3
            values["compute_p50_ms"] = _percentile_ms(self._computes, 50)
            values["command_wait_p50_ms"] = _percentile_ms(self._waits, 50)
        self._outputs.episode_event(self.stamp_ns, values)

    # -- stepping ---------------------------------------------------------------------------

    def _advance(self, command: np.ndarray) -> None:
        started = self._clock()
        self._step_times.append(started)
        result = self.sim.step(command) if self._frames is None else self.sim.step(command, render=False)
        self._tick += 1
        self.stamp_ns = stamp_ns_of_tick(self._tick)
        self._max_reward = max(self._max_reward, result.reward)
        frame_follows = self._frames is not None and self.sim.renders_step(result.observation.step)
        self._observation(result.observation, reward=result.reward, success=result.success, done=result.done,
                          frame_follows=frame_follows)
        if frame_follows:
            assert self._frames is not None
            self._frames.submit(self.stamp_ns, self.sim.frame_state())
        self._computes.append(self._clock() - started)
        if result.done:
            self._end_episode(success=result.success, reason="success" if result.success else "step_limit")

    def _observation(
        self, observation: Observation, *, reward: int, success: bool, done: bool, frame_follows: bool = False,
    ) -> None:
        step = SimStep(
            episode_id=self.episode_id, step=observation.step, reward=reward, success=success, done=done,
            image=observation.image is not None or frame_follows,
        )
        self._outputs.observation(self.stamp_ns, observation, step)
        self._last_topics = [*OBSERVATION_TOPICS, *([topics.CAMERA_IMAGE] if observation.image is not None else [])]
        self._count_sent()
        self._last_publish = self._clock()

    def _start_frames(self) -> Frames:
        if self.config.render == "process":
            assert self._frame_deliverer is not None
            deliverer, arguments = self._frame_deliverer()
            # The child shares the sim's session (its autogroup) with the tick's thread: at nice 19
            # it yields to the tick whenever both want the core, and takes what the tick leaves.
            return FrameProcess(self.sim.config, deliverer, arguments, nice=MAX_NICENESS,
                                idle=self.config.background_scheduler == "idle",
                                delivered=lambda stamp_ns: self._count_sent([topics.CAMERA_IMAGE]))
        # Under SCHED_FIFO the frame thread would hold a core as long as the tick does: it leaves
        # it. (Nice 10 for it as well made the ticks later under normal scheduling, and frames
        # were dropped: docs/results/realtime/README.md.)
        return FrameThread(self.sim.model, self.sim.config, self._frame, setup=use_background_thread)

    def _frame(self, stamp_ns: int, image: np.ndarray) -> None:
        """The frame thread's delivery: out, and counted."""
        self._outputs.frame(stamp_ns, image)
        self._count_sent([topics.CAMERA_IMAGE])

    def _count_sent(self, names: Sequence[str] | None = None) -> None:
        with self._sent_lock:
            for name in self._last_topics if names is None else names:
                wire = self._wire.get(name, name)
                self._sent[wire] = self._sent.get(wire, 0) + 1

    def resend_due(self) -> None:
        """Timer: re-send the current observation when waiting and idle for ``resend_period``."""
        waiting = not self._realtime or self._awaiting_plan
        if not self.running or not waiting or self._clock() - self._last_publish < self.config.resend_period_s:
            return
        self.counters["resends"] += 1
        self._outputs.resend()
        self._count_sent()
        self._last_publish = self._clock()

    def control_tick(self) -> None:
        """Real time: one control step of the executing plan (the node's wall-clock timer)."""
        if not self.running or self._awaiting_plan:
            return
        tick = self.plans.tick(self.sim.episode_step)
        self._held = tick.command
        self._outputs.executed(self.stamp_ns, tick.command)
        if tick.switch is not None:
            switch = tick.switch
            self._outputs.chunk_switch(self.stamp_ns, ChunkSwitchMessage(
                episode_id=self.episode_id, step=switch.step, anchor_step=switch.anchor_step, jump=switch.jump,
                age_ms=switch.age_ms,
            ))
        self._advance(tick.command)

    # -- inputs -----------------------------------------------------------------------------

    def trajectory(self, stamp_ns: int, names: Sequence[str], points: Sequence[np.ndarray], times_ns: Sequence[int]) -> None:
        if not self.running:
            return
        try:
            self.plans.offer(stamp_ns, list(names), list(points), list(times_ns), current_step=self.sim.episode_step)
            self._awaiting_plan = False
        except TrajectoryRefused as refusal:
            if self._throttle.allows("trajectory"):
                self._log("warning", f"refused trajectory ({refusal.counter.replace('_', ' ')}) at step "
                                     f"{self.sim.episode_step}: {refusal}; the last valid plan keeps running "
                                     f"({self.plans.counters[refusal.counter]} this episode)")

    def command(self, stamp_ns: int, positions: np.ndarray, problem: str | None = None) -> None:
        """Lockstep: the command for the observation stamped ``stamp_ns``; ``problem``: why the
        node could not take it (its joint names), checked after its stamp."""
        if not self.running:
            return
        if stamp_ns != self.stamp_ns:
            self.counters["stale_commands"] += 1
            return
        reason = problem if problem is not None else validate_command(positions)
        self.last_refusal = reason
        if reason is not None:
            self.counters["rejected_commands"] += 1
            self._log("warning", f"rejected command for step {self.sim.episode_step}: {reason}; holding the last valid "
                                 f"command ({self.counters['rejected_commands']} rejected this episode)")
        else:
            self._held = positions
        self._waits.append(self._clock() - self._last_publish)
        self._advance(self._held)

    def halt(self, reason: str) -> None:
        if not self.running:
            return
        self._log("warning", f"halt requested: {reason}")
        self._end_episode(success=False, reason=f"halted: {reason}")

    def close(self) -> None:
        """Stop the frame thread and release the sim's GL contexts."""
        if self._frames is not None:
            self._frames.close()
        self.sim.close()

    @property
    def held(self) -> np.ndarray:
        """The last valid command ``(14,)`` (the start pose before the first)."""
        return self._held
