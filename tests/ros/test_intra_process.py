"""acorn_ros.intra_process: composed nodes hand messages over in the process, and only once.

The router's rules run against real rclpy publishers and subscriptions of a probe node (their
middleware copies are never taken there); the whole of it runs in a child process
(``intra_process_child.py``) with intra-process delivery enabled before rclpy starts, beside this
test's probe in another process, over real Fast DDS.
"""

from __future__ import annotations

import json
import subprocess
import sys
import xml.etree.ElementTree as ElementTree
from pathlib import Path
from typing import Any

import pytest

from acorn.environment import FASTDDS_PROFILE
from acorn.errors import ConfigError
from acorn_ros.intra_process import IGNORE_LOCAL_ENDPOINTS, IntraProcess, enable, local_profile
from ros_support import Probe, node_env

NS = "{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}"
CHILD = Path(__file__).with_name("intra_process_child.py")


def properties(path: Path) -> list[tuple[str, str]]:
    root = ElementTree.parse(path).getroot()
    default = next(p for p in root.iter(f"{NS}participant") if p.get("is_default_profile") == "true")
    return [(entry.findtext(f"{NS}name"), entry.findtext(f"{NS}value")) for entry in default.iter(f"{NS}property")]


def test_the_local_profile_is_the_stacks_with_local_endpoints_ignored(tmp_path: Path) -> None:
    path = local_profile(FASTDDS_PROFILE, tmp_path)
    assert properties(path) == [(IGNORE_LOCAL_ENDPOINTS, "true")]
    root = ElementTree.parse(path).getroot()
    shipped = ElementTree.parse(FASTDDS_PROFILE).getroot()
    for element in shipped.iter(f"{NS}transport_descriptor"):  # the transports are kept as they were
        name = element.findtext(f"{NS}transport_id")
        kept = [d for d in root.iter(f"{NS}transport_descriptor") if d.findtext(f"{NS}transport_id") == name]
        assert [ElementTree.tostring(d) for d in kept] == [ElementTree.tostring(element)]
    assert local_profile(FASTDDS_PROFILE, tmp_path) == path  # one file per content
    again = local_profile(path, tmp_path)  # the property is set once, not twice
    assert properties(again) == [(IGNORE_LOCAL_ENDPOINTS, "true")]


def test_a_profile_without_a_default_participant_gets_one_and_a_broken_one_is_refused(tmp_path: Path) -> None:
    plain = tmp_path / "plain.xml"
    plain.write_text('<?xml version="1.0"?><dds><profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">'
                     '<participant profile_name="other"><rtps/></participant></profiles></dds>')
    assert properties(local_profile(plain, tmp_path)) == [(IGNORE_LOCAL_ENDPOINTS, "true")]
    assert properties(local_profile(None, tmp_path)) == [(IGNORE_LOCAL_ENDPOINTS, "true")]
    broken = tmp_path / "broken.xml"
    broken.write_text("<profiles><participant>")
    with pytest.raises(ConfigError, match="cannot read the Fast DDS profile .*broken.xml"):
        local_profile(broken, tmp_path)


def test_a_profile_copy_that_cannot_be_written_is_a_clear_error(tmp_path: Path) -> None:
    not_a_folder = tmp_path / "file"
    not_a_folder.write_text("")
    with pytest.raises(ConfigError, match="cannot write the composed process's Fast DDS profile .*TMPDIR"):
        local_profile(FASTDDS_PROFILE, not_a_folder)


def test_another_middleware_is_refused() -> None:
    with pytest.raises(ConfigError, match="needs rmw_fastrtps_cpp .*rmw_cyclonedds_cpp"):
        enable({"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"})


def run(router: IntraProcess, limit: int = 100) -> int:
    return router.deliver(lambda callback, *args: callback(*args), limit)


@pytest.fixture
def node(ros_domain: int) -> Any:
    probe = Probe(ros_domain)
    try:
        yield probe.node
    finally:
        probe.close()


def test_a_subscription_gets_what_the_middleware_would_give_it(node: Any) -> None:
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    router = IntraProcess()
    typed: list[Any] = []
    raw: list[Any] = []
    reliable: list[Any] = []
    order: list[str] = []
    router.add_subscription(node.create_subscription(String, "/a", lambda m: (typed.append(m), order.append("a")), 2))
    router.add_subscription(node.create_subscription(String, "/a", raw.append, 10, raw=True))
    infos: list[Any] = []
    router.add_subscription(node.create_subscription(String, "/a", lambda _m, info: infos.append(info), 10))
    router.add_subscription(node.create_subscription(String, "/b", lambda m: (reliable.append(m), order.append("b")), 10))
    a = node.create_publisher(String, "/a", 10)
    b = node.create_publisher(String, "/b", QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT))
    b_reliable = node.create_publisher(String, "/b", 10)
    a, b, b_reliable = (router.add_publisher(publisher) for publisher in (a, b, b_reliable))
    assert a.topic_name == "/a" and not hasattr(a.publisher, "_route")  # rclpy's object left as it is
    sent = [String(data=str(i)) for i in range(3)]
    for message in sent:
        a.publish(message)
    b.publish(String(data="best effort"))  # a reliable subscription does not match a best-effort publisher
    b_reliable.publish(String(data="reliable"))
    assert router.pending
    assert run(router) == 2 + 3 + 3 + 1  # 3 sent on /a, the depth-2 subscription keeps the last 2
    assert not router.pending
    assert typed == sent[1:] and typed[0] is sent[1]  # the publisher's own objects
    assert raw == [serialize_message(message) for message in sent]
    assert [m.data for m in reliable] == ["reliable"]
    assert [info["publication_sequence_number"] for info in infos] == [1, 2, 3]  # the writer's, as rclpy gives them
    assert all(info["source_timestamp"] > 0 for info in infos)
    assert order == ["a", "a", "b"]  # publish order across topics


def test_bytes_published_reach_a_typed_subscription_as_a_message(node: Any) -> None:
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    router = IntraProcess()
    received: list[Any] = []
    router.add_subscription(node.create_subscription(String, "/c", received.append, 10))
    publisher = node.create_publisher(String, "/c", 10)
    publisher = router.add_publisher(publisher)
    publisher.publish(serialize_message(String(data="bytes")))
    run(router)
    assert received == [String(data="bytes")]


def test_a_late_transient_local_subscription_gets_the_publishers_last_messages(node: Any) -> None:
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from std_msgs.msg import String

    latched = QoSProfile(depth=2, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    router = IntraProcess()
    publisher = node.create_publisher(String, "/latched", latched)
    publisher = router.add_publisher(publisher)
    for text in ("one", "two", "three"):
        publisher.publish(String(data=text))
    late: list[Any] = []
    volatile: list[Any] = []
    router.add_subscription(node.create_subscription(String, "/latched", late.append, latched))
    router.add_subscription(node.create_subscription(String, "/latched", volatile.append, 10))
    run(router)
    assert [m.data for m in late] == ["two", "three"]
    assert volatile == []


def test_deliveries_come_a_pass_at_a_time_and_stop_for_a_destroyed_subscription(node: Any) -> None:
    from std_msgs.msg import String

    router = IntraProcess()
    received: list[Any] = []
    subscription = node.create_subscription(String, "/d", received.append, 100)
    router.add_subscription(subscription)
    publisher = node.create_publisher(String, "/d", 10)
    publisher = router.add_publisher(publisher)
    for i in range(10):
        publisher.publish(String(data=str(i)))
    assert run(router, limit=8) == 8 and router.pending
    assert run(router, limit=8) == 2 and not router.pending
    publisher.publish(String(data="after"))
    router.remove(subscription)
    assert run(router) == 0 and len(received) == 10


def test_composed_nodes_get_each_local_message_once_and_other_processes_get_them_all(ros_domain: int) -> None:
    from std_msgs.msg import String

    from acorn_ros.qos import STATE_QOS

    probe = Probe(ros_domain)
    try:
        outside = probe.collect(String, "/intra/chatter", STATE_QOS)
        child = subprocess.Popen([sys.executable, str(CHILD)], env=node_env(ros_domain), stdout=subprocess.PIPE,
                                 stderr=subprocess.STDOUT, text=True)
        try:
            probe.spin_until(lambda: child.poll() is not None, 30.0)
            output = child.communicate(timeout=30)[0]
        finally:
            child.kill()
        assert child.returncode == 0, output
        result = json.loads(output.strip().splitlines()[-1])
        probe.spin_until(lambda: len(outside) >= len(result["sent"]), 5.0)
    finally:
        probe.close()
    assert result["local"] == result["sent"]  # each once, in order, the other thread's too
    assert result["sent"][-1] == "from another thread"
    assert result["woken_after_s"] < 2.0  # its publication woke the executor's 10 s wait
    assert result["matched"] == 1  # the middleware matched the probe only, not the local listener
    assert result["graph_subscriptions"] == 2  # the graph shows both
    assert [m.data for m in outside] == result["sent"]
