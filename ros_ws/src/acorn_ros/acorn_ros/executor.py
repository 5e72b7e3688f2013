"""A single-threaded executor that builds one wait set and calls callbacks directly.

rclpy's ``SingleThreadedExecutor`` builds a new wait set for every callback it runs: it enters
every entity's handle, allocates an ``rcl_wait_set_t``, wraps the one callback it picks in a
``Task`` coroutine, and triggers its own guard condition twice per callback, so the next wait
returns at once only to build everything again. For the stack (fourteen numbers a message, a
handful of messages a step) that machinery was about half of a process's CPU per message (a
JointState ping-pong between two processes: 641 → 321-364 CPU-µs per round trip).

:class:`LeanExecutor` keeps rclpy's node interface (``add_node``, ``spin``, ``spin_once``,
``spin_until_future_complete``, ``create_task``, ``wake``, ``shutdown``: it is an rclpy
``Executor``) and changes only how it waits: one wait set kept across waits (re-made only when
the number of entities grows), every entity that is ready after a wait served in that pass
(subscriptions first, then timers, guard conditions, clients, services and waitables: a timer
that judges silence, such as the monitor's bag close or the sim's re-send, sees the messages
that were already waiting; rclpy serves timers first),
plain callbacks called directly, and a coroutine a callback returns run as an rclpy ``Task``.
Callback groups are not consulted: in one thread no two callbacks ever overlap. With
:mod:`acorn_ros.intra_process` enabled it also runs the process's local deliveries (up to
``DELIVERIES_PER_PASS`` a pass, before the middleware's messages of that pass, with a wait of zero
while more are due).
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from typing import Any

from rclpy.exceptions import InvalidHandle
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.task import Future, Task
from rclpy.utilities import timeout_sec_to_nsec

from acorn_ros import intra_process

__all__ = ["LeanExecutor"]


class LeanExecutor(Executor):
    """Runs callbacks in the thread that calls :meth:`spin`, one wait set for all its waits."""

    def __init__(self, *, context: Any = None) -> None:
        super().__init__(context=context)
        self._wait_set: Any = None
        self._capacity: tuple[int, ...] = (-1,) * 6
        self._cached: _Entities | None = None
        self._local = intra_process.active()

    def wake(self) -> None:
        self._cached = None  # a node created or destroyed an entity
        super().wake()

    def add_node(self, node: Any) -> bool:
        self._cached = None
        return super().add_node(node)

    def remove_node(self, node: Any) -> None:
        self._cached = None
        super().remove_node(node)

    def spin_once(self, timeout_sec: float | None = None) -> None:
        self._spin_once_impl(timeout_sec_to_nsec(timeout_sec))

    def spin_once_until_future_complete(self, future: Future, timeout_sec: Any = None) -> None:
        future.add_done_callback(lambda _: self.wake())
        # Executor.spin_until_future_complete passes the time left as a TimeoutObject.
        self._spin_once_impl(timeout_sec_to_nsec(getattr(timeout_sec, "timeout", timeout_sec)))

    def shutdown(self, timeout_sec: float | None = None) -> bool:
        done = super().shutdown(timeout_sec)
        self._release_wait_set()
        self._cached = None
        return done

    def _release_wait_set(self) -> None:
        if self._wait_set is not None:
            self._wait_set.destroy_when_not_in_use()
            self._wait_set = None
            self._capacity = (-1,) * 6

    def _run_tasks(self) -> bool:
        """Step the pending tasks (coroutines, ``create_task``); True if one ran."""
        with self._tasks_lock:
            tasks = [entry for entry in self._tasks if not entry[0].done()]
            self._tasks = tasks
        ran = False
        for task, _entity, _node in tasks:
            if not task.executing() and not task.done():
                task()
                ran = True
                if task.exception() is not None:
                    raise task.exception()
        return ran

    def _call(self, callback: Any, *args: Any) -> None:
        result = callback(*args)
        if inspect.iscoroutine(result):
            task = Task(result, executor=self)
            with self._tasks_lock:
                self._tasks.append((task, None, None))

    def _entities(self) -> _Entities:
        """The nodes' entities, gathered again only when they may have changed: :meth:`wake` (a
        node calls it on every entity created or destroyed), add_node / remove_node, or a wait
        that saw the executor's guard fire (an entity made in another thread while these lists
        were being gathered)."""
        if self._cached is None:
            self._cached = _Entities.gather(self.get_nodes(), (self._guard, self._sigint_gc))
        return self._cached

    def _spin_once_impl(self, timeout_ns: int) -> None:
        """Wait up to ``timeout_ns`` (forever if negative) and serve everything that is ready."""
        if self._is_shutdown:
            return
        if self._run_tasks():
            timeout_ns = 0
        local = self._local
        if local is not None:
            if local.pending:
                timeout_ns = 0
            local.attach(self._guard.trigger)
        entities = self._entities()
        if any(need > have for need, have in zip(entities.counts, self._capacity, strict=True)):
            self._release_wait_set()
            context = self._context.handle
            if context is None:
                raise ExternalShutdownException()
            with context:
                self._wait_set = _rclpy.WaitSet(*entities.counts, context)
            self._capacity = entities.counts
        wait_set = self._wait_set
        with wait_set:
            wait_set.clear_entities()
            for handle in entities.subscription_handles:
                wait_set.add_subscription(handle)
            for handle in entities.guard_handles:
                wait_set.add_guard_condition(handle)
            for handle in entities.timer_handles:
                wait_set.add_timer(handle)
            for handle in entities.client_handles:
                wait_set.add_client(handle)
            for handle in entities.service_handles:
                wait_set.add_service(handle)
            for waitable in entities.waitables:
                waitable.add_to_wait_set(wait_set)
            wait_set.wait(timeout_ns)
            if self._is_shutdown:
                return
            if not self._context.ok():
                raise ExternalShutdownException()
            timers_ready = wait_set.get_ready_entities("timer") if entities.timers else ()
            subscriptions_ready = wait_set.get_ready_entities("subscription")
            clients_ready = wait_set.get_ready_entities("client") if entities.clients else ()
            services_ready = wait_set.get_ready_entities("service")
            guards_ready = wait_set.get_ready_entities("guard_condition")
            waitables_ready = [
                (waitable, waitable.take_data()) for waitable in entities.waitables if waitable.is_ready(wait_set)
            ]
        if entities.guard_pointer in guards_ready:
            self._cached = None
        if local is not None:
            local.deliver(self._call)
        for pointer in subscriptions_ready:
            subscription = entities.subscriptions[pointer]
            taken = _take(subscription, "take_message", subscription.msg_type, subscription.raw)
            if taken is None:
                continue
            if subscription._callback_type is subscription.CallbackType.MessageOnly:
                self._call(subscription.callback, taken[0])
            else:
                self._call(subscription.callback, *taken)
        for pointer in timers_ready:
            timer = entities.timers[pointer]
            try:
                with timer.handle:
                    # rcl reports a cancelled timer as ready; rclpy checks again too.
                    if not timer.handle.is_timer_ready():
                        continue
                    timer.handle.call_timer()
            except InvalidHandle:
                continue  # destroyed by a callback of this pass
            self._call(timer.callback)
        for pointer in guards_ready:
            guard = entities.guards.get(pointer)
            if guard is not None and guard.callback is not None:
                self._call(guard.callback)
        for pointer in clients_ready:
            client = entities.clients[pointer]
            header, response = _take(client, "take_response", client.srv_type.Response) or (None, None)
            if header is None:
                continue
            try:
                future = client.get_pending_request(header.request_id.sequence_number)
            except KeyError:
                continue  # the request was cancelled
            future._set_executor(self)
            future.set_result(response)
        for pointer in services_ready:
            service = entities.services[pointer]
            request, header = _take(service, "service_take_request", service.srv_type.Request) or (None, None)
            if header is None:
                continue
            response = service.callback(request, service.srv_type.Response())
            if inspect.iscoroutine(response):
                raise TypeError(f"service {service.srv_name}: LeanExecutor runs plain service callbacks only")
            service.send_response(response, header)
        for waitable, data in waitables_ready:
            for future in waitable._futures:
                future._set_executor(self)
            task = Task(waitable.execute, (data,), executor=self)
            task()
            if not task.done():
                with self._tasks_lock:
                    self._tasks.append((task, waitable, None))
        self._run_tasks()


def _take(entity: Any, method: str, *args: Any) -> Any:
    """``entity.handle.<method>(*args)`` with the handle held; None when a callback of this pass
    destroyed the entity."""
    try:
        with entity.handle:
            return getattr(entity.handle, method)(*args)
    except InvalidHandle:
        return None


@dataclass(frozen=True)
class _Entities:
    """What one wait waits on: each kind's entities by their handle's pointer (the keys rcl's ready
    lists give), their handles in wait-set order, and the wait set's capacity."""

    subscriptions: dict[int, Any]
    timers: dict[int, Any]
    clients: dict[int, Any]
    services: dict[int, Any]
    guards: dict[int, Any]  # the nodes' own guard conditions
    guard_pointer: int  # the executor's guard condition
    subscription_handles: tuple[Any, ...]
    timer_handles: tuple[Any, ...]
    client_handles: tuple[Any, ...]
    service_handles: tuple[Any, ...]
    guard_handles: tuple[Any, ...]
    waitables: tuple[Any, ...]
    counts: tuple[int, ...]

    @staticmethod
    def gather(nodes: list[Any], executor_guards: tuple[Any, ...]) -> _Entities:
        def by_pointer(entities: list[Any]) -> dict[int, Any]:
            return {entity.handle.pointer: entity for entity in entities}

        subscriptions = [entity for node in nodes for entity in node.subscriptions]
        timers = [entity for node in nodes for entity in node.timers]
        clients = [entity for node in nodes for entity in node.clients]
        services = [entity for node in nodes for entity in node.services]
        guards = [entity for node in nodes for entity in node.guards]
        waitables = tuple(entity for node in nodes for entity in node.waitables)
        all_guards = [*executor_guards, *guards]
        counts = [len(subscriptions), len(all_guards), len(timers), len(clients), len(services), 0]
        for waitable in waitables:
            extra = waitable.get_num_entities()
            counts[0] += extra.num_subscriptions
            counts[1] += extra.num_guard_conditions
            counts[2] += extra.num_timers
            counts[3] += extra.num_clients
            counts[4] += extra.num_services
            counts[5] += extra.num_events
        return _Entities(
            subscriptions=by_pointer(subscriptions), timers=by_pointer(timers), clients=by_pointer(clients),
            services=by_pointer(services), guards=by_pointer(guards), guard_pointer=executor_guards[0].handle.pointer,
            subscription_handles=tuple(entity.handle for entity in subscriptions),
            timer_handles=tuple(entity.handle for entity in timers),
            client_handles=tuple(entity.handle for entity in clients),
            service_handles=tuple(entity.handle for entity in services),
            guard_handles=tuple(entity.handle for entity in all_guards),
            waitables=waitables, counts=tuple(counts),
        )
