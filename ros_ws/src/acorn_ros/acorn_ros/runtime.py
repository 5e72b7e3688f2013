"""What every node of the package shares: declared-and-validated parameters and ``main``.

Parameters are declared up front from a table of :class:`ParameterSpec`; the validation callback
is registered *before* declaration, so defaults, YAML files and ``-p`` overrides are all checked,
and later ``ros2 param set`` calls are checked by the same functions.

:func:`run_node` is the body of every node's ``main``: it initialises rclpy, builds the node
(a configuration error stops the process with one clear line and exit code 2, no traceback),
spins, and on Ctrl-C / SIGTERM destroys the node and shuts down without a traceback.

Nodes spin on rclpy's own ``SingleThreadedExecutor`` unless the process opts into the fast path:
``ACORN_EXECUTOR=lean`` (:data:`EXECUTOR_VARIABLE`; ``acorn run --composed`` sets it for every
process it starts) picks :class:`~acorn_ros.executor.LeanExecutor`, and a composed process
(:mod:`acorn_ros.composed`, whose in-process hand-over that executor runs) always uses it. No
node's result depends on which one runs it or on the order it serves ready callbacks in (the
stock-versus-fast-path e2e test compares whole bags).
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.node import Node

from acorn import exit_codes
from acorn.deploy.parameters import ParameterSpec, Validator, in_range, one_of
from acorn.deploy.stage_log import Log, LogLevel
from acorn.environment import apply_defaults
from acorn.errors import AcornError, ConfigError
from acorn_ros import intra_process

#: Exit code of a node that refused its configuration.
EXIT_CONFIG_ERROR = exit_codes.CONFIG_ERROR
#: The environment variable that picks a node process's executor, and its values (the first is the default).
EXECUTOR_VARIABLE = "ACORN_EXECUTOR"
EXECUTORS = ("stock", "lean")
#: How a node's log names the executor that spins it (then ``stock (SingleThreadedExecutor)`` or ``lean (LeanExecutor)``).
EXECUTOR_LOG = "executor: "
#: The line a node logs once it is ready (subscriptions, publishers and services exist).
READY_MESSAGE = "ready"

__all__ = [
    "EXECUTORS", "EXECUTOR_LOG", "EXECUTOR_VARIABLE", "EXIT_CONFIG_ERROR", "READY_MESSAGE", "ParameterSpec", "StackNode",
    "Validator", "declare_parameters", "executor_kind", "in_range", "make_executor", "one_of", "run_node", "run_nodes",
    "stage_log",
]


def declare_parameters(node: object, specs: Sequence[ParameterSpec]) -> None:
    """Register the validation callback, then declare every parameter of ``specs`` on ``node``.

    Raises rclpy's InvalidParameterValueException / InvalidParameterTypeException for a refused
    default or override, and :class:`~acorn.errors.ConfigError` for an override (``-p`` or a
    parameters file) of a parameter the node does not declare; :func:`run_node` turns those into
    one clear line.
    """
    from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult

    by_name = {spec.name: spec for spec in specs}

    def on_set(parameters: list[Any]) -> SetParametersResult:
        for parameter in parameters:
            spec = by_name.get(parameter.name)
            if spec is None or spec.validate is None:
                continue
            reason = spec.validate(parameter.value)
            if reason is not None:
                return SetParametersResult(
                    successful=False, reason=f"parameter '{parameter.name}': {reason}"
                )
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)  # type: ignore[attr-defined]
    node.declare_parameters(  # type: ignore[attr-defined]
        "",
        [
            (
                spec.name,
                spec.default,
                ParameterDescriptor(description=spec.description, read_only=spec.read_only),
            )
            for spec in specs
        ],
    )
    refuse_undeclared_overrides(node)


def refuse_undeclared_overrides(node: object) -> None:
    """Raise :class:`ConfigError` naming every override no declared parameter takes.

    rclpy keeps an override of an undeclared name and ignores it, so ``-p presett:=heavy`` would
    run with the default preset without a word. It offers no public view of the overrides.
    """
    overrides = getattr(node, "_parameter_overrides", {})
    unknown = sorted(name for name in overrides if not node.has_parameter(name))  # type: ignore[attr-defined]
    if unknown:
        known = sorted(name for name in node._parameters)  # type: ignore[attr-defined]
        raise ConfigError(
            f"{node.get_name()} has no parameter {', '.join(repr(n) for n in unknown)} "  # type: ignore[attr-defined]
            f"(misspelled?); its parameters: {', '.join(known)}"
        )


def use_node_scheduling(node: Any, niceness: int, scheduler: str = "normal") -> None:
    """Apply a node's ``nice`` and ``scheduler`` parameters (:data:`acorn.deploy.scheduling.NICE_PARAMETER`,
    :data:`~acorn.deploy.scheduling.SCHEDULER_PARAMETER`) to its whole process, logging them; a
    refusal is warned about and the node runs as it was."""
    from acorn.deploy.scheduling import use_idle_scheduling, use_niceness

    if niceness:
        refused = use_niceness(int(niceness))
        if refused:
            node.get_logger().warning(f"nice {niceness} refused ({refused}); running at the normal priority")
        else:
            node.get_logger().info(f"running at nice {niceness}")
    if scheduler == "idle":
        refused = use_idle_scheduling()
        if refused:
            node.get_logger().warning(f"SCHED_IDLE refused ({refused}); running under normal scheduling")
        else:
            node.get_logger().info("running under SCHED_IDLE")


class StackNode(Node):
    """A node of the stack: an rclpy Node whose publishers and subscriptions get no default QoS
    event handler unless the call passes its own ``event_callbacks``.

    rclpy gives every publisher and subscription handlers that log an incompatible QoS or type;
    each is one more waitable the executor adds to every wait set it builds, per message. The
    stack's QoS is fixed and tested (and another tool's subscriber still warns on its own side);
    leaving the handlers out took 1.4-2.6 CPU-ms off a lockstep step (``acorn bench stack``,
    ``docs/results/overhead/README.md``).

    Once :func:`acorn_ros.intra_process.enable` was called (nodes composed in one process), its
    publishers and subscriptions are also routes of the process's intra-process delivery.
    """

    def get_logger(self) -> Any:  # rclpy's is unannotated
        return super().get_logger()  # type: ignore[no-untyped-call]

    def create_publisher(self, *args: Any, **kwargs: Any) -> Any:
        kwargs.setdefault("event_callbacks", PublisherEventCallbacks(use_default_callbacks=False))
        publisher = super().create_publisher(*args, **kwargs)
        if (local := intra_process.active()) is not None:
            return local.add_publisher(publisher)  # a RoutedPublisher: the node publishes through it
        return publisher

    def create_subscription(self, *args: Any, **kwargs: Any) -> Any:
        kwargs.setdefault("event_callbacks", SubscriptionEventCallbacks(use_default_callbacks=False))
        subscription = super().create_subscription(*args, **kwargs)
        if (local := intra_process.active()) is not None:
            local.add_subscription(subscription)
        return subscription

    def destroy_publisher(self, publisher: Any) -> bool:
        publisher = getattr(publisher, "publisher", publisher)  # a RoutedPublisher's rclpy publisher
        if (local := intra_process.active()) is not None:
            local.remove(publisher)
        return super().destroy_publisher(publisher)

    def destroy_subscription(self, subscription: Any) -> bool:
        if (local := intra_process.active()) is not None:
            local.remove(subscription)
        return super().destroy_subscription(subscription)


def executor_kind(env: dict[str, str] | None = None) -> str:
    """The executor a node process spins on: ``lean`` in a composed process (its in-process
    hand-over runs in that executor), else :data:`EXECUTOR_VARIABLE` (default ``stock``).

    Raises:
        ConfigError: the variable names no executor of :data:`EXECUTORS`.
    """
    if intra_process.active() is not None:
        return "lean"
    kind = (os.environ if env is None else env).get(EXECUTOR_VARIABLE, "") or EXECUTORS[0]
    if kind not in EXECUTORS:
        raise ConfigError(f"{EXECUTOR_VARIABLE}={kind!r} names no executor; use one of {', '.join(EXECUTORS)} "
                          f"(stock: rclpy's SingleThreadedExecutor, the default; lean: the fast path)")
    return kind


def make_executor(kind: str, *, context: Any = None) -> Any:
    """A new executor of ``kind`` (:func:`executor_kind` says which): rclpy's
    ``SingleThreadedExecutor`` for ``stock``, :class:`~acorn_ros.executor.LeanExecutor` for ``lean``."""
    if kind == "lean":
        from acorn_ros.executor import LeanExecutor

        return LeanExecutor(context=context)
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor(context=context)


def stage_log(node: Any) -> Log:
    """A stage's log sink for ``node``: its logger, or stderr once the context is shut down (after
    SIGINT/SIGTERM rosout cannot take a line)."""

    def log(level: LogLevel, text: str) -> None:
        # rclpy refuses one call site logging at several severities, hence one call each.
        if not node.context.ok():
            print(f"[{level.upper()}] [{node.get_name()}]: {text}", file=sys.stderr, flush=True)
        elif level == "error":
            node.get_logger().error(text)
        elif level == "warning":
            node.get_logger().warning(text)
        else:
            node.get_logger().info(text)

    return log


def run_node(factory: Callable[[], object], args: Sequence[str] | None = None, *, drain_s: float | None = None) -> int:
    """:func:`run_nodes` of one node (the body of every node's ``main``)."""
    return run_nodes([factory], args, drain_s=drain_s)


def run_nodes(
    factories: Sequence[Callable[[], object]], args: Sequence[str] | None = None, *, drain_s: float | None = None
) -> int:
    """Init rclpy, build the nodes with ``factories`` (in order), spin them with one executor
    (:func:`make_executor`) until Ctrl-C / SIGTERM, clean up (in reverse order).

    With ``drain_s``, SIGINT / SIGTERM do not shut the context down at once: the nodes first
    process what is already queued for ``drain_s`` seconds, then are closed (a recorder
    finalises its bag), so nothing received is lost.

    Returns the process exit code: 0 after a clean stop, ``EXIT_CONFIG_ERROR`` when a node
    refused its parameters (the reason is printed as one line on stderr).
    """
    apply_defaults()
    import rclpy
    from rclpy.exceptions import ParameterException
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    try:
        kind = executor_kind()
    except ConfigError as error:
        print(f"error: {error}", file=sys.stderr, flush=True)
        return EXIT_CONFIG_ERROR
    stop = threading.Event()
    options = SignalHandlerOptions.ALL if drain_s is None else SignalHandlerOptions.NO
    rclpy.init(args=list(sys.argv if args is None else args), signal_handler_options=options)
    previous = {} if drain_s is None else {
        signum: signal.signal(signum, lambda *_: stop.set()) for signum in (signal.SIGINT, signal.SIGTERM)
    }
    nodes: list[Any] = []
    try:
        try:
            for factory in factories:
                nodes.append(factory())
        except (AcornError, ParameterException) as error:
            message = str(error).strip() or type(error).__name__
            print(f"error: {message}", file=sys.stderr, flush=True)
            return EXIT_CONFIG_ERROR
        from acorn_ros import intra_process

        intra_process.release_profile()  # the participant exists: Fast DDS has read the profile copy
        _spin(nodes, stop, drain_s, kind)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # A signal that lands while rclpy is inside a C++ call (e.g. converting a message it
        # takes) surfaces as pybind11's RuntimeError rather than KeyboardInterrupt. After the
        # signal handler has shut the context down that is a clean stop; otherwise a real error.
        if rclpy.ok():
            raise
    finally:
        # A Ctrl-C in a terminal reaches every process of the group, and `ros2 launch` forwards
        # one more to its children: a second SIGINT must not interrupt the clean-up midway.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        for node in reversed(nodes):
            close = getattr(node, "close", None)
            if callable(close):
                close()
            node.destroy_node()
        rclpy.try_shutdown()
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    return 0


def _spin(nodes: Sequence[Any], stop: threading.Event, drain_s: float | None, kind: str) -> None:
    import rclpy

    executor = make_executor(kind)
    for node in nodes:
        node.get_logger().info(f"{EXECUTOR_LOG}{kind} ({type(executor).__name__})")  # which runs where, in every log
        executor.add_node(node)
    if drain_s is None:
        executor.spin()
    else:
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
        deadline = time.monotonic() + drain_s
        while time.monotonic() < deadline and rclpy.ok():
            executor.spin_once(timeout_sec=0.05)
    for node in nodes:
        executor.remove_node(node)
