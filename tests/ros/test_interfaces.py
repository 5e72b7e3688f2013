"""The acorn_interfaces package make setup builds: every .msg/.srv of ros_ws is installed, current,
and (de)serialises through rclpy's generated type support, NaN and constants included."""

from __future__ import annotations

import importlib
import math
import sys
from pathlib import Path

import pytest

from acorn.ros_build import INTERFACES

pytestmark = pytest.mark.ros

SOURCES = sorted([*INTERFACES.glob("msg/*.msg"), *INTERFACES.glob("srv/*.srv")])
INSTALLED = Path(sys.prefix) / "share" / "acorn_interfaces"


def test_the_package_has_the_messages_the_stack_sends() -> None:
    assert {path.stem for path in SOURCES} >= {
        "SimStep", "EpisodeEvent", "PolicyStatus", "NoiseEvent", "ChunkSwitch", "RecorderStatus", "SafetyTerms", "Reset"}


@pytest.mark.parametrize("source", SOURCES, ids=lambda path: path.name)
def test_every_definition_is_installed_as_it_is_in_the_source(source: Path) -> None:
    installed = INSTALLED / source.parent.name / source.name
    assert installed.is_file(), f"{installed} missing: run make setup"
    assert installed.read_text() == source.read_text(), f"{installed} is older than {source}: run make setup"
    module = importlib.import_module(f"acorn_interfaces.{source.parent.name}")
    assert hasattr(module, source.stem)


def test_safety_terms_round_trip_with_nan_and_the_level_constants() -> None:
    from acorn_interfaces.msg import SafetyTerms
    from rclpy.serialization import deserialize_message, serialize_message

    sent = SafetyTerms(episode_id=3, step=17, am_j_step=0.25, am_e_step=math.nan, tdl_high_priority=2,
                       tdl_outside=["left_waist", "left_elbow"], level=SafetyTerms.WARN, alerts="am_j_step 0.25 > 0.2")
    sent.header.stamp.sec, sent.header.stamp.nanosec = 1, 20_000_000
    got = deserialize_message(serialize_message(sent), SafetyTerms)
    assert (got.episode_id, got.step, got.am_j_step, got.tdl_high_priority, list(got.tdl_outside), got.level) == (
        3, 17, 0.25, 2, ["left_waist", "left_elbow"], SafetyTerms.WARN)
    assert math.isnan(got.am_e_step) and got.header.stamp.nanosec == 20_000_000
    assert (SafetyTerms.OK, SafetyTerms.WARN, SafetyTerms.ERROR) == (0, 1, 2)


def test_the_reset_request_defaults_to_the_next_seed_sentinel() -> None:
    from acorn_interfaces.srv import Reset

    assert Reset.Request().seed == Reset.Request.NEXT_SEED == -1
    assert Reset.Request(seed=42).seed == 42
    reply = Reset.Response(success=True, episode_id=0, seed=42)
    assert (reply.success, reply.episode_id, reply.seed, reply.message) == (True, 0, 42, "")


def _sample(name: str, kind: str) -> object:
    """A value of a field's type that is not its default (so a swapped field would show)."""
    if kind.startswith("sequence<string"):
        return [f"{name}_a", f"{name}_b"]
    if kind.startswith("sequence<double"):
        return [0.5, -1.25]
    if kind.startswith("sequence<"):
        return [3, 4]
    if kind == "string":
        return f"text of {name}"
    if kind in ("double", "float"):
        return 0.1 + len(name)
    if kind == "boolean":
        return True
    return len(name) % 7 + 1


@pytest.mark.parametrize("name", sorted(path.stem for path in INTERFACES.glob("msg/*.msg")))
def test_the_cores_cdr_of_each_message_is_rclpys_serialisation(name: str) -> None:
    """The ROS-free core builds these messages' CDR with rosbags from the same .msg files
    (acorn.interfaces): as long as what rclpy's generated type support writes, each decoding as
    the other's message. (Byte for byte they differ only in alignment padding, which rclpy leaves
    uninitialised: 0x3a where rosbags writes 0.)"""
    from rclpy.serialization import deserialize_message, serialize_message

    from acorn.bag import messages

    cls = getattr(importlib.import_module("acorn_interfaces.msg"), name)
    fields = {field: _sample(field, kind) for field, kind in cls.get_fields_and_field_types().items() if field != "header"}
    ros = cls(**fields)
    ros.header.stamp.sec, ros.header.stamp.nanosec = 3, 40_000_000
    core = messages.stack_message(3_040_000_000, f"acorn_interfaces/msg/{name}", fields)
    wire = serialize_message(ros)
    assert len(core) == len(wire)
    assert deserialize_message(core, cls) == ros
    decoded = messages.deserialize(wire, f"acorn_interfaces/msg/{name}")
    assert messages.fields_of(decoded) == fields and messages.time_ns_of(decoded.header.stamp) == 3_040_000_000


@pytest.mark.parametrize("name", sorted(path.stem for path in INTERFACES.glob("msg/*.msg")))
def test_the_type_hash_bags_record_is_rosidls(name: str) -> None:
    """rosbag2 records each type's RIHS01 hash; the core's (rosbags) must equal rosidl's."""
    import json

    from acorn.bag.schemas import message_definition

    full = f"acorn_interfaces/msg/{name}"
    generated = json.loads((INSTALLED / "msg" / f"{name}.json").read_text())
    (expected,) = [entry["hash_string"] for entry in generated["type_hashes"] if entry["type_name"] == full]
    assert message_definition(full)[1] == expected


def test_message_class_finds_standard_and_stack_types_by_their_bag_names_and_says_what_is_wrong() -> None:
    from acorn_interfaces.msg import EpisodeEvent
    from sensor_msgs.msg import JointState

    from acorn_ros.messages import message_class

    assert message_class("sensor_msgs/msg/JointState") is JointState
    assert message_class("acorn_interfaces/msg/EpisodeEvent") is EpisodeEvent
    with pytest.raises(ValueError, match="package/msg/Name"):
        message_class("sensor_msgs/JointState")
    with pytest.raises(ValueError, match="not installed here.*install its package"):
        message_class("no_such_pkg/msg/Thing")
    with pytest.raises(ValueError, match="not installed here"):
        message_class("sensor_msgs/msg/NoSuchMessage")
