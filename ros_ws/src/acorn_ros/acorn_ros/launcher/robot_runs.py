"""An operator of robot-mode runs from Python: start a run, wait for its end, optionally reset a
simulated robot first. What ``ros2 service call`` does by hand, for a script
(``acorn robot --runs``, :mod:`acorn_ros.bench.latency_driver`).

A run is started with the policy node's ``~/start_run`` (acorn_interfaces/srv/Reset, the seed);
it is refused while the arms are away from the start pose or no joint state or camera frame has
come yet, so the start is tried again for ``start_timeout_s``. Its end is the policy's END event
on :data:`acorn.topics.RUN_EVENTS`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

from acorn import topics

#: How often a refused start is tried again [s].
START_RETRY_S = 0.2


class RunError(RuntimeError):
    """A run could not be started or did not end in time (the message says which and why)."""


@dataclass(frozen=True)
class RunEnd:
    """A run's END event: its seed, why it ended and how many steps it took."""

    run_id: int
    seed: int
    reason: str
    steps: int


class RunOperator:
    """Starts runs through ``node`` (an rclpy node this object spins) in ``namespace``."""

    def __init__(self, node: Any, namespace: str = topics.NAMESPACE, *, sim_reset: bool = False) -> None:
        from acorn_interfaces.msg import EpisodeEvent
        from acorn_interfaces.srv import Reset
        from std_srvs.srv import Trigger

        from acorn_ros.qos import EVENT_SUBSCRIBER_QOS

        self._node = node
        self._end_code = EpisodeEvent.END
        self.ends: list[RunEnd] = []
        node.create_subscription(EpisodeEvent, topics.in_namespace(topics.RUN_EVENTS, namespace), self._on_event,
                                 EVENT_SUBSCRIBER_QOS)
        self._start = node.create_client(Reset, f"{namespace}/acorn_policy_node/start_run")
        self._stop = node.create_client(Trigger, f"{namespace}/acorn_policy_node/stop_run")
        self._reset = node.create_client(Reset, f"{namespace}/sim_bridge_node/reset") if sim_reset else None
        self._outcome = node.create_client(Trigger, f"{namespace}/sim_bridge_node/task_outcome") if sim_reset else None

    def _on_event(self, message: Any) -> None:
        if message.event == self._end_code:
            self.ends.append(RunEnd(int(message.episode_id), int(message.seed), str(message.reason), int(message.steps)))

    def spin_for(self, seconds: float) -> None:
        import rclpy

        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(self._node, timeout_sec=min(0.02, max(0.0, end - time.monotonic())))

    def call(self, client: Any, request: Any, timeout_s: float = 30.0) -> Any:
        """``request`` to ``client``'s service; RunError if it is not there or does not answer."""
        import rclpy

        if not client.wait_for_service(timeout_sec=timeout_s):
            raise RunError(f"no {client.srv_name} service after {timeout_s:g} s: is the node running, in this domain?")
        future = client.call_async(request)
        rclpy.spin_until_future_complete(self._node, future, timeout_sec=timeout_s)
        if future.result() is None:
            raise RunError(f"{client.srv_name} did not answer in {timeout_s:g} s")
        return future.result()

    def run(self, seed: int, *, start_timeout_s: float = 10.0, end_timeout_s: float = 60.0) -> RunEnd:
        """One run of ``seed``: the simulated robot reset first (if this operator resets one), the
        start tried until accepted, then its END awaited."""
        from acorn_interfaces.srv import Reset

        if self._reset is not None:
            reset = self.call(self._reset, Reset.Request(seed=seed))
            if not reset.success:
                raise RunError(f"the simulated robot refused reset {seed}: {reset.message}")
            self.spin_for(0.5)  # the arms at the start pose, joint states of it on the wire
        count = len(self.ends)
        deadline = time.monotonic() + start_timeout_s
        refusals: list[str] = []
        while True:
            started = self.call(self._start, Reset.Request(seed=seed))
            if started.success:
                break
            refusals.append(started.message)
            if time.monotonic() > deadline:
                raise RunError(f"run {seed} did not start within {start_timeout_s:g} s: first refusal "
                               f"{refusals[0]!r}, last {refusals[-1]!r}")
            self.spin_for(START_RETRY_S)
        deadline = time.monotonic() + end_timeout_s
        while len(self.ends) == count:
            if time.monotonic() > deadline:
                raise RunError(f"run {seed} did not end within {end_timeout_s:g} s (stop it with "
                               f"{self._stop.srv_name})")
            self.spin_for(0.05)
        return self.ends[-1]

    def outcome(self) -> str:
        """The simulated robot's judgement of the last run (``~/task_outcome``'s JSON)."""
        from std_srvs.srv import Trigger

        if self._outcome is None:
            raise RunError("a robot has no task outcome: only the simulated one (sim_reset) says it")
        return str(self.call(self._outcome, Trigger.Request()).message)
