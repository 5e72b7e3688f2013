"""acorn_ros.executor.LeanExecutor: the stack's executor serves every kind of entity rclpy's does.

Real rclpy and Fast DDS in one process (its own context and ROS domain): publishers and
subscriptions, timers, a service answered to a client, parameter services, guard conditions,
tasks, and entities created or destroyed while it spins.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from typing import Any

import pytest

from acorn_ros.executor import LeanExecutor
from ros_support import Probe

TIMEOUT_S = 10.0


@pytest.fixture
def harness(ros_domain: int) -> Iterator[Probe]:
    """A probe node spun by LeanExecutor."""
    probe = Probe(ros_domain, executor_type=LeanExecutor)
    try:
        yield probe
    finally:
        probe.close()


def publisher_and_list(probe: Probe, topic: str, *, raw: bool = False) -> tuple[Any, list[Any]]:
    """A String publisher on ``topic`` and the list its matched subscription appends to."""
    from std_msgs.msg import String

    received: list[Any] = []
    probe.node.create_subscription(String, topic, received.append, 10, raw=raw)
    publisher = probe.node.create_publisher(String, topic, 10)
    probe.wait_for_subscribers(publisher, 1, TIMEOUT_S)
    return publisher, received


def test_subscription_gets_every_message_in_order_plain_and_raw(harness: Probe) -> None:
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import String

    publisher, received = publisher_and_list(harness, "/lean/plain")
    raw_publisher, raw_received = publisher_and_list(harness, "/lean/raw", raw=True)
    for index in range(5):
        publisher.publish(String(data=f"m{index}"))
        raw_publisher.publish(String(data=f"r{index}"))
    assert harness.spin_until(lambda: len(received) == 5 and len(raw_received) == 5, TIMEOUT_S)
    assert [message.data for message in received] == [f"m{index}" for index in range(5)]
    assert all(isinstance(payload, bytes) for payload in raw_received)
    assert [deserialize_message(payload, String).data for payload in raw_received] == [f"r{index}" for index in range(5)]


def test_timer_fires_and_a_cancelled_timer_does_not(harness: Probe) -> None:
    fired: list[str] = []
    harness.node.create_timer(0.01, lambda: fired.append("running"))
    cancelled = harness.node.create_timer(0.01, lambda: fired.append("cancelled"))
    cancelled.cancel()
    assert harness.spin_until(lambda: fired.count("running") >= 5, TIMEOUT_S)
    assert "cancelled" not in fired


def test_service_answers_a_client_through_spin_until_future_complete(harness: Probe) -> None:
    from std_srvs.srv import Trigger

    def answer(request: Any, response: Any) -> Any:
        response.success, response.message = True, "answered"
        return response

    harness.node.create_service(Trigger, "/lean/trigger", answer)
    client = harness.node.create_client(Trigger, "/lean/trigger")
    assert harness.spin_until(client.service_is_ready, TIMEOUT_S)
    future = client.call_async(Trigger.Request())
    harness.executor.spin_until_future_complete(future, timeout_sec=TIMEOUT_S)
    assert future.done() and future.result().message == "answered"


def test_parameter_services_answer(harness: Probe) -> None:
    """What ``ros2 param get`` asks: the node's own parameter service, served by this executor."""
    from rcl_interfaces.srv import GetParameters

    harness.node.declare_parameter("gain", 2.5)
    client = harness.node.create_client(GetParameters, "/test_probe/get_parameters")
    assert harness.spin_until(client.service_is_ready, TIMEOUT_S)
    future = client.call_async(GetParameters.Request(names=["gain"]))
    assert harness.spin_until(future.done, TIMEOUT_S)
    assert future.result().values[0].double_value == 2.5


def test_entities_created_and_destroyed_inside_callbacks(harness: Probe) -> None:
    """The executor keeps its entity lists between waits: a subscription created in a callback
    must be served next, and one destroyed in a callback must not be called again."""
    from std_msgs.msg import String

    received: list[Any] = []
    late: list[Any] = []
    created: list[Any] = []

    def on_first(message: Any) -> None:
        received.append(message)
        if not created:
            created.append(harness.node.create_subscription(String, "/lean/late", late.append, 10))
        elif message.data == "destroy":
            harness.node.destroy_subscription(first)

    first = harness.node.create_subscription(String, "/lean/first", on_first, 10)
    publisher = harness.node.create_publisher(String, "/lean/first", 10)
    harness.wait_for_subscribers(publisher, 1, TIMEOUT_S)
    publisher.publish(String(data="create"))
    assert harness.spin_until(lambda: bool(created), TIMEOUT_S)
    late_publisher = harness.node.create_publisher(String, "/lean/late", 10)
    assert harness.spin_until(lambda: late_publisher.get_subscription_count() == 1, TIMEOUT_S)
    late_publisher.publish(String(data="late"))
    assert harness.spin_until(lambda: len(late) == 1, TIMEOUT_S)
    publisher.publish(String(data="destroy"))
    assert harness.spin_until(lambda: len(received) == 2, TIMEOUT_S)
    publisher.publish(String(data="after"))
    harness.spin_for(0.5)
    assert [message.data for message in received] == ["create", "destroy"]


def test_guard_condition_task_and_coroutine_callback(harness: Probe) -> None:
    from std_msgs.msg import String

    calls: list[str] = []
    guard = harness.node.create_guard_condition(lambda: calls.append("guard"))

    async def task() -> str:
        calls.append("task")
        return "done"

    async def on_message(message: Any) -> None:
        calls.append(f"async {message.data}")

    harness.node.create_subscription(String, "/lean/async", on_message, 10)
    publisher = harness.node.create_publisher(String, "/lean/async", 10)
    assert harness.spin_until(lambda: publisher.get_subscription_count() == 1, TIMEOUT_S)
    guard.trigger()
    future = harness.executor.create_task(task)
    publisher.publish(String(data="hello"))
    assert harness.spin_until(lambda: {"guard", "task", "async hello"} <= set(calls), TIMEOUT_S)
    assert future.result() == "done"


def test_spin_returns_when_the_context_shuts_down(harness: Probe) -> None:
    from rclpy.executors import ExternalShutdownException

    ended: list[str] = []

    def spin() -> None:
        try:
            harness.executor.spin()
            ended.append("returned")
        except ExternalShutdownException:
            ended.append("external shutdown")

    thread = threading.Thread(target=spin)
    thread.start()
    time.sleep(0.2)
    harness.context.shutdown()
    thread.join(TIMEOUT_S)
    assert not thread.is_alive(), "spin() kept running after the context shut down"
    assert ended


def test_a_waiting_message_is_served_before_a_timer_of_the_same_pass(harness: Probe) -> None:
    """A timer that judges silence (the monitor's bag close) must see what already arrived."""
    from std_msgs.msg import String

    order: list[str] = []
    harness.node.create_subscription(String, "/lean/order", lambda message: order.append("message"), 10)
    publisher = harness.node.create_publisher(String, "/lean/order", 10)
    assert harness.spin_until(lambda: publisher.get_subscription_count() == 1, TIMEOUT_S)
    harness.node.create_timer(0.01, lambda: order.append("timer"))
    harness.executor.spin_once(timeout_sec=0)  # the new timer's entity lists
    order.clear()
    publisher.publish(String(data="x"))
    time.sleep(0.05)  # the message waits and the timer is due: both ready for the next wait
    harness.executor.spin_once(timeout_sec=0)
    assert order[:2] == ["message", "timer"]
