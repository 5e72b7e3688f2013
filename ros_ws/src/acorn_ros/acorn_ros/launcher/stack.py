# Over 400 lines: one class, a stack's whole lifecycle (start, discovery, episodes, bag
# read-back, ordered stop); its graph checks, outcomes and command lines are their own modules.
"""Running the stack: start the nodes, wait until they see each other, run episodes, stop.

:class:`Stack` is a context manager. On entry it leases a ROS domain, writes the parameters
file, starts every node as its own process and waits until all of them are in the ROS graph,
the reset service answers and the control loop's topics have publishers and subscribers. On
exit (normal, exception, Ctrl-C or SIGTERM turned into KeyboardInterrupt by the caller) it
stops every node (SIGINT, escalating to SIGTERM and SIGKILL), so nothing is left running and
the monitor finalises its bag.

:meth:`Stack.run_episode` resets the sim (its ``seed`` parameter was set once; each reset uses
and increments it) and waits for the episode's end event. A node that exits, or a loop that
stops stepping for ``stall_timeout_s``, makes the episode invalid: it is reported, never scored.
When recording, it then waits for the monitor to finalise the episode's bag and reads it back
(:func:`check_bag`): a recording that failed or a bag that is not one whole episode makes the
episode invalid too; the steps the bag holds and the messages it lost are reported. With
``defer_check`` that read runs in a thread of its own while the caller goes on to the next episode
(:meth:`Stack.finish_check` waits for it): the launcher is otherwise idle while an episode runs.
"""

from __future__ import annotations

import json
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

from acorn import topics
from acorn.bag.metadata import METADATA_FILE
from acorn.deploy.recording import bag_name
from acorn.deploy.scheduling import thread_ids, use_idle_scheduling
from acorn.launcher.config import (
    MONITOR_NODE,
    PROFILE_VARIABLES,
    RunConfig,
    check_policy,
    node_environment,
    node_process_env,
    write_parameters_file,
)
from acorn.launcher.outcome import EpisodeOutcome, NodeDied, StackError, check_bag
from acorn.launcher.processes import NodeProcess, interrupts_received, stop_all
from acorn.payloads import RECORDER_READY, RESET_REASON, EpisodeEvent, PayloadError, RecorderStatus, SimStep
from acorn_ros.launcher.domain import DomainLease, discovery_port, lease_domain, port_is_free
from acorn_ros.launcher.graph import missing_in_graph, stack_publisher
from acorn_ros.launcher.nodes import COMPOSED_PROCESS, composed_command, node_command, node_parameter_files
from acorn_ros.runtime import EXECUTOR_VARIABLE, StackNode, executor_kind, make_executor

RESET_TIMEOUT_S = 20.0
#: While an episode runs the launcher looks every this many seconds [s] and waits POLL_CALLBACKS
#: times without blocking (each wait serves one message of every subscription that has one: the
#: newest step, events, recorder statuses).
POLL_S = 0.05
POLL_CALLBACKS = 4
#: In real time the launcher looks this seldom [s]: its main thread keeps the normal policy in the
#: nodes' session (it starts them), where each look takes a core from the sim's tick for a moment;
#: nothing it does there needs more (the end event, progress every 0.5 s, stalls of seconds).
REALTIME_POLL_S = 0.25
#: How long the monitor may take to finalise a bag after the episode's end event [s] (in lockstep
#: until every message of the episode is in or nothing has arrived for ``close_quiet``, 0.1 s; at
#: most ``close_grace``, 0.5 s; then it writes the summary).
BAG_CLOSE_TIMEOUT_S = 15.0
#: How often [s] the launcher looks for the ended episode's finalised bag (in lockstep the monitor
#: finalises it within milliseconds once every message of the episode is in).
BAG_POLL_S = 0.005
#: How long a launcher in a domain the user chose listens for another stack before starting its own.
FOREIGN_STACK_WAIT_S = 5.0


class Stack:
    """The four (or three, without recording) nodes of one run, and a launcher node to drive them."""

    def __init__(self, config: RunConfig, *, log_dir: Path, env: dict[str, str] | None = None) -> None:
        self.config = config
        self.log_dir = Path(log_dir)
        self._base_env = dict(os.environ if env is None else env)
        self.processes: dict[str, NodeProcess] = {}
        self._lease: DomainLease | None = None
        self._context: Any = None
        self._node: Any = None
        self._executor: Any = None
        self._executor_kind = "stock"  # the launcher's node's executor: the nodes' (set in start)
        self._events: list[dict[str, str]] = []
        self._last_step_wall = time.monotonic()
        self._current_step = 0
        self._last_where: tuple[int, int] | None = None
        self._recorder_ready = False
        self._recording_failures: dict[int, str] = {}  # episode id -> the monitor's reason
        self.exit_codes: dict[str, int] = {}
        self.current: EpisodeOutcome | None = None  # the episode running (or last run)
        self._checker: ThreadPoolExecutor | None = None  # deferred bag read-backs, one at a time
        self._threads_before: set[int] = set()
        self._checks: dict[int, Future[None]] = {}  # id(outcome) -> its deferred check

    @property
    def domain_id(self) -> int:
        if self._lease is None:
            raise StackError("the stack is not running")
        return self._lease.domain_id

    # -- bring-up ---------------------------------------------------------------------------

    def __enter__(self) -> Stack:
        try:
            self._start()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _start(self) -> None:
        check_policy(self.config)  # a bad checkpoint is refused before any node starts
        self._lease = lease_domain(self.config.domain_id, check=False)
        # the shipped profile: shared memory large enough for camera frames
        env = node_environment(self.config, node_process_env(self._base_env, self._lease.domain_id))
        if self.config.composed:  # the fast path: every process of the stack on the lean executor
            env[EXECUTOR_VARIABLE] = "lean"
        self._executor_kind = executor_kind(env)  # a misspelled ACORN_EXECUTOR stops here, with the reason
        # The launcher's own participant too (read when rclpy creates it).
        for name in PROFILE_VARIABLES:
            if name in env:
                os.environ[name] = env[name]
        self._threads_before = set(thread_ids())  # the caller's; the launcher's middleware adds its own
        shared_domain = self.config.domain_id is not None  # leased domains are this stack's alone
        if shared_domain:
            # Someone is in the domain when its discovery port is bound (before our own participant binds it).
            occupied = not port_is_free(discovery_port(self._lease.domain_id))
            self._start_launcher_node(self._lease.domain_id)
            if occupied:
                self._refuse_a_stack_already_there()
        overrides = write_parameters_file(self.config, self.log_dir / "parameters.yaml")
        separate = list(self.config.nodes)
        if self.config.composed:
            # The control loop in one process; the monitor (recording) stays off its path, on its own.
            loop = [node for node in self.config.nodes if node != MONITOR_NODE]
            separate = [node for node in self.config.nodes if node == MONITOR_NODE]
            files = [path for node in loop for path in node_parameter_files(node, overrides)[:-1]]
            command = composed_command(loop, [*files, overrides], self.config.namespace)
            self.processes[COMPOSED_PROCESS] = NodeProcess.start(
                COMPOSED_PROCESS, command, env=env, log_path=self.log_dir / f"{COMPOSED_PROCESS}.log",
                sessions=self.config.sessions,
            )
        for node in separate:
            command = node_command(node, node_parameter_files(node, overrides), self.config.namespace)
            self.processes[node] = NodeProcess.start(node, command, env=env, log_path=self.log_dir / f"{node}.log",
                                                     sessions=self.config.sessions)
        (self.log_dir / "processes.json").write_text(
            json.dumps(
                {
                    "domain_id": self._lease.domain_id,
                    "launcher_pid": os.getpid(),
                    "nodes": {name: {"pid": p.pid, "command": p.command} for name, p in self.processes.items()},
                },
                indent=2,
            )
        )
        if not shared_domain:
            self._start_launcher_node(self._lease.domain_id)
        self._wait_until_discovered()
        if self._background_idle:
            self._idle_middleware()

    @property
    def _background_idle(self) -> bool:
        """Real time with the work that can wait under SCHED_IDLE (``background_scheduler`` idle):
        the launcher's own waits too (its middleware wakes at every sim step, in the nodes'
        session under ``--sessions shared``)."""
        return self.config.mode == "realtime" and self.config.background_scheduler == "idle"

    def _idle_middleware(self) -> None:
        """The threads the launcher's rclpy context started (the middleware's: they receive every
        sim step) under SCHED_IDLE, and by inheritance what they start. The calling thread keeps
        its scheduling: it starts the nodes (a child inherits its thread's policy, and leaving
        SCHED_IDLE needs privilege), and so do the threads the caller had before."""
        launcher = set(thread_ids()) - self._threads_before - {threading.get_native_id()}
        refused = use_idle_scheduling(threads=sorted(launcher))
        if refused:
            print(f"acorn: the launcher's middleware threads keep normal scheduling: {refused}", file=sys.stderr,
                  flush=True)

    def _refuse_a_stack_already_there(self) -> None:
        """In a domain the user chose, another stack in this namespace would share our topics and
        reset service (each bag would hold the other's episodes): refuse to start beside it.
        Called only when the domain's discovery port is already bound (someone is there: another
        stack, or the user's own tools); the launcher then listens up to
        :data:`FOREIGN_STACK_WAIT_S` for the stack's topics (discovery took 2.3 s on this 2-core
        machine under load)."""
        deadline = time.monotonic() + FOREIGN_STACK_WAIT_S
        namespace = self.config.namespace
        while True:
            found = stack_publisher(self._node, namespace)
            if found is not None:
                node, topic = found
                raise StackError(
                    f"ROS domain {self.config.domain_id} already has a stack in namespace {namespace}: {node} "
                    f"publishes {topic}; stop it, or give this run another --domain-id or --namespace"
                )
            if time.monotonic() > deadline:
                return
            self._spin(0.1)

    def _start_launcher_node(self, domain_id: int) -> None:
        import rclpy
        from acorn_interfaces.msg import EpisodeEvent as EpisodeEventMessage
        from acorn_interfaces.msg import RecorderStatus as RecorderStatusMessage
        from acorn_interfaces.msg import SimStep as SimStepMessage
        from acorn_interfaces.srv import Reset
        from rclpy.context import Context
        from rclpy.signals import SignalHandlerOptions

        from acorn_ros.qos import EVENT_SUBSCRIBER_QOS, PROGRESS_QOS, RECORDER_STATUS_QOS

        self._context = Context()
        # No rclpy signal handlers: Ctrl-C must reach the caller as KeyboardInterrupt so it can
        # stop the nodes in order.
        rclpy.init(context=self._context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        # It prints (no rosout: two stacks in one process would share the logger name) and has no
        # parameters to serve; its entities get no QoS event handlers (StackNode says why).
        self._node = StackNode(
            "acorn_launcher", namespace=self.config.namespace, context=self._context, enable_rosout=False,
            start_parameter_services=False,
        )
        self._executor = make_executor(self._executor_kind, context=self._context)
        self._executor.add_node(self._node)
        self._reset_client = self._node.create_client(Reset, topics.relative(topics.RESET_SERVICE))
        self._event_sub = self._node.create_subscription(
            EpisodeEventMessage, topics.relative(topics.EPISODE_EVENTS), self._on_event, EVENT_SUBSCRIBER_QOS
        )
        self._step_sub = self._node.create_subscription(
            SimStepMessage, topics.relative(topics.SIM_STEP), self._on_step, PROGRESS_QOS
        )
        self._recorder_sub = self._node.create_subscription(
            RecorderStatusMessage, topics.relative(topics.RECORDER_STATUS), self._on_recorder_status, RECORDER_STATUS_QOS
        )

    def _on_event(self, message: Any) -> None:
        from acorn_ros.messages import read_key_values

        self._events.append(read_key_values(message))

    def _on_recorder_status(self, message: Any) -> None:
        from acorn_ros.messages import read_key_values

        try:
            status = RecorderStatus.parse(read_key_values(message))
        except PayloadError:
            return  # the monitor never sends one; nothing the launcher could act on
        if status.state == RECORDER_READY:
            self._recorder_ready = True
        else:
            self._recording_failures.setdefault(status.episode_id, status.reason)

    def _on_step(self, message: Any) -> None:
        from acorn_ros.messages import read_key_values

        try:
            step = SimStep.parse(read_key_values(message))
        except PayloadError:
            return  # not progress the launcher can follow; the nodes log malformed sim steps
        where = (step.episode_id, step.step)
        if where != self._last_where:  # progress, not a re-sent observation
            self._last_where = where
            self._last_step_wall = time.monotonic()
            self._current_step = step.step

    def _spin(self, seconds: float) -> None:
        before = interrupts_received()
        try:
            self._executor.spin_once(timeout_sec=seconds)
        except RuntimeError as error:
            # Ctrl-C / SIGTERM (raised as KeyboardInterrupt by the handler) landing while rclpy
            # converts a taken message in C++ surfaces as pybind11's error: an interrupt that
            # arrived meanwhile makes it the interrupt, whatever the error's text.
            if interrupts_received() != before:
                raise KeyboardInterrupt from error
            raise

    def _poll(self) -> None:
        """While an episode runs: sleep, then serve what arrived meanwhile. The step subscription
        keeps only the newest step, so the launcher wakes every POLL_S (REALTIME_POLL_S in real
        time), not at every step."""
        time.sleep(REALTIME_POLL_S if self.config.mode == "realtime" else POLL_S)
        for _ in range(POLL_CALLBACKS):
            self._spin(0.0)

    def check_processes(self) -> None:
        """Raise :class:`NodeDied` if any node has exited."""
        for process in self.processes.values():
            if process.returncode() is not None:
                raise NodeDied(process)

    def missing_endpoints(self) -> list[str]:
        """What the graph still lacks for the run (empty when everything is discovered)."""
        namespace = self.config.namespace
        missing = missing_in_graph(self._node, namespace, self.config.nodes, self.config.mode)
        if self.config.record and not self._recorder_ready:
            # Only the monitor knows when its readers have matched every writer; a step published
            # before that would be missing from the bag.
            missing.append(f"{MONITOR_NODE} matched to every recorded topic")
        if not self._reset_client.service_is_ready():
            missing.append(f"service {topics.in_namespace(topics.RESET_SERVICE, namespace)}")
        if self._event_sub.get_publisher_count() < 1:
            missing.append(f"launcher matched to {topics.in_namespace(topics.EPISODE_EVENTS, namespace)}")
        return missing

    def _wait_until_discovered(self) -> None:
        deadline = time.monotonic() + self.config.startup_timeout_s
        while True:
            self.check_processes()
            missing = self.missing_endpoints()
            if not missing:
                return
            if time.monotonic() > deadline:
                raise StackError(
                    f"the stack did not come up within {self.config.startup_timeout_s:.0f} s; still missing: "
                    + "; ".join(missing)
                    + f" (node logs in {self.log_dir})"
                )
            self._spin(0.1)

    # -- episodes ---------------------------------------------------------------------------

    def _reset(self, seed: int) -> tuple[int, int]:
        """Start the sim's episode of ``seed``: its ``(episode_id, seed used)``."""
        from acorn_interfaces.srv import Reset

        future = self._reset_client.call_async(Reset.Request(seed=seed))
        deadline = time.monotonic() + RESET_TIMEOUT_S
        while not future.done():
            self.check_processes()
            if time.monotonic() > deadline:
                service = topics.in_namespace(topics.RESET_SERVICE, self.config.namespace)
                raise StackError(f"{service} did not answer within {RESET_TIMEOUT_S:.0f} s")
            self._spin(0.05)
        response = future.result()
        if not response.success:
            raise StackError(f"reset refused: {response.message}")
        return int(response.episode_id), int(response.seed)

    def run_episode(
        self, index: int, on_progress: Callable[[int], None] | None = None, *, defer_check: bool = False
    ) -> EpisodeOutcome:
        """Run episode ``index`` (seed ``config.seed + index``) to its end event.

        Raises :class:`NodeDied` when a node exits meanwhile (the outcome is then invalid, and
        the caller must stop); a stall returns an invalid outcome. ``defer_check``: return once
        the bag is finalised and read it back in the background; the outcome is final only after
        :meth:`finish_check`.
        """
        outcome = EpisodeOutcome(index=index, seed=self.config.seed + index)
        started = time.monotonic()
        expected_seed = self.config.seed + index
        outcome.episode_id, outcome.seed = self._reset(expected_seed)
        self.current = outcome
        service = topics.in_namespace(topics.RESET_SERVICE, self.config.namespace)
        if outcome.seed != expected_seed:  # known at once: do not run the wrong episode to its end
            outcome.invalidate(f"the sim ran seed {outcome.seed}, this launcher asked for seed {expected_seed} "
                               f"(is the node serving {service} the stack's own sim_bridge_node?)")
            outcome.wall_time_s = time.monotonic() - started
            return outcome
        self._last_step_wall = time.monotonic()
        last_progress = 0.0
        while True:
            end = next(
                (
                    e
                    for e in self._events
                    if e.get("event") == "end" and e.get("episode_id") == str(outcome.episode_id)
                ),
                None,
            )
            if end is not None:
                break
            self.check_processes()
            waited = time.monotonic() - self._last_step_wall
            if waited > outcome.longest_pause_s:
                outcome.longest_pause_s, outcome.pause_step = waited, self._current_step
            if waited > self.config.stall_timeout_s:
                outcome.reason = f"stalled: no sim step for {self.config.stall_timeout_s:.0f} s"
                outcome.wall_time_s = time.monotonic() - started
                return outcome
            if on_progress is not None and time.monotonic() - last_progress > 0.5:
                on_progress(self._current_step)
                last_progress = time.monotonic()
            self._poll()
        outcome.end_event = end
        try:
            ended = EpisodeEvent.parse(end)
        except PayloadError as error:
            outcome.reason = f"the sim's end event cannot be read: {error}"
            outcome.wall_time_s = time.monotonic() - started
            return outcome
        wall_time_s = ended.number("wall_time_s")
        outcome.wall_time_s = wall_time_s if math.isfinite(wall_time_s) else time.monotonic() - started
        outcome.steps, outcome.max_reward, outcome.success = ended.steps, ended.max_reward, ended.success
        outcome.reason = ended.reason
        outcome.valid = True
        if ended.reason == RESET_REASON:  # this launcher resets only between episodes: the reset came from elsewhere
            outcome.invalidate(f"cut short by a reset this launcher did not make (another node called {service}, "
                               "or another stack shares this ROS domain and namespace)")
        if self.config.record:
            self._wait_for_bag(outcome)
            arguments = (outcome, self.bag_path(outcome), self.recording_failure(outcome.episode_id))
            if defer_check:
                if self._checker is None:
                    self._checker = ThreadPoolExecutor(
                        max_workers=1, thread_name_prefix="acorn-bag-check",
                        initializer=_idle_bag_check if self._background_idle else None,
                    )
                self._checks[id(outcome)] = self._checker.submit(check_bag, *arguments)
            else:
                check_bag(*arguments)
        return outcome

    def check_done(self, outcome: EpisodeOutcome) -> bool:
        """Whether :meth:`finish_check` would return at once for ``outcome``."""
        check = self._checks.get(id(outcome))
        return check is None or check.done()

    def finish_check(self, outcome: EpisodeOutcome) -> EpisodeOutcome:
        """Wait until the deferred read-back of ``outcome``'s bag (``run_episode(...,
        defer_check=True)``) has judged it; ``outcome`` as it stands then. Immediate when there is
        none. An unexpected error of the check is raised here."""
        check = self._checks.pop(id(outcome), None)
        if check is not None:
            check.result()
        return outcome

    def bag_path(self, outcome: EpisodeOutcome) -> Path:
        """Where the monitor writes the bag of ``outcome``'s episode."""
        name = bag_name(self.config.policy, self.config.noise_spec.label, outcome.seed, outcome.episode_id)
        return Path(self.config.bag_dir).resolve() / name

    def recording_failure(self, episode_id: int) -> str | None:
        """Why the monitor could not record episode ``episode_id`` (its recorder status), or None."""
        return self._recording_failures.get(episode_id)

    def _wait_for_bag(self, outcome: EpisodeOutcome) -> None:
        path = self.bag_path(outcome) / METADATA_FILE
        deadline = time.monotonic() + BAG_CLOSE_TIMEOUT_S
        while not path.is_file() and self.recording_failure(outcome.episode_id) is None:
            self.check_processes()
            if time.monotonic() > deadline:
                return  # check_bag reports the bag as not closed
            self._spin(BAG_POLL_S)

    # -- shutdown ---------------------------------------------------------------------------

    def close(self) -> None:
        """Stop every node (SIGINT, then escalate) and release the domain. Idempotent."""
        if self._checker is not None:  # the bags are finalised: a deferred check only reads one
            self._checker.shutdown(wait=True)
            self._checker = None
        if self.processes and not self.exit_codes:
            try:
                self.exit_codes = stop_all(list(self.processes.values()))
            except KeyboardInterrupt:  # a second Ctrl-C: no more waiting, but nothing left behind
                for process in self.processes.values():
                    process.signal_group(signal.SIGKILL)
                    process.popen.wait()
                self.exit_codes = {name: int(p.popen.returncode) for name, p in self.processes.items()}
                self._release()
                raise
        self._release()

    def _release(self) -> None:
        if self._node is not None:
            import rclpy

            self._executor.shutdown()
            self._node.destroy_node()
            rclpy.try_shutdown(context=self._context)
            self._node = None
        if self._lease is not None:
            self._lease.release()
            self._lease = None


def _idle_bag_check() -> None:
    """The deferred bag read-back's thread under SCHED_IDLE (see :meth:`Stack._idle_middleware`):
    it reads a whole bag while the next real-time episode runs."""
    refused = use_idle_scheduling(threads=[threading.get_native_id()])
    if refused:
        print(f"acorn: the bag read-back keeps normal scheduling: {refused}", file=sys.stderr, flush=True)
