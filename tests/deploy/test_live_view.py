"""The Foxglove live view, read by a websocket client speaking the Foxglove protocol
(foxglove.sdk.v1, the ws-protocol spec: advertise, subscribe, binary message frames)."""

from __future__ import annotations

import asyncio
import json
import math

import numpy as np
import pytest

pytest.importorskip("foxglove")
websockets = pytest.importorskip("websockets")

from acorn import topics  # noqa: E402
from acorn.bag import messages  # noqa: E402
from acorn.deploy.live_view import FORWARDED, SAFETY_VALUES_TOPIC, LiveView, safety_numbers  # noqa: E402
from acorn.errors import ConfigError  # noqa: E402
from foxglove_client import assert_ros2_channel, collect  # noqa: E402


def test_safety_terms_become_json_numbers():
    got = safety_numbers({"am_j_step": "0.25", "am_e_mean": "nan", "halted": "false", "alerts": "jump > 0.3", "step": "12"})
    assert got == {"am_j_step": 0.25, "am_e_mean": None, "halted": 0.0, "alerts": "jump > 0.3", "step": 12.0}
    json.dumps(got, allow_nan=False)  # valid JSON: no NaN


def test_an_unforwarded_topic_and_a_taken_port_are_refused():
    view = LiveView(port=0)
    try:
        with pytest.raises(ConfigError, match="does not forward /acorn/sim/step"):
            view.forward(topics.SIM_STEP, b"", 0)
        with pytest.raises(ConfigError, match=f"cannot serve the live view on 127.0.0.1:{view.port}"):
            LiveView(port=view.port)
    finally:
        view.close()


def test_the_camera_is_forwarded_at_its_reduced_rate():
    view = LiveView(port=0, camera_period_s=0.1)
    try:
        frame = messages.image(0, np.zeros((4, 4, 3), np.uint8))
        sent = [view.forward(topics.CAMERA_IMAGE, frame, step * 20_000_000) for step in range(20)]  # 50 Hz, 0.4 s
        assert sent == [step % 5 == 0 for step in range(20)]
    finally:
        view.close()


def test_a_websocket_client_decodes_the_forwarded_messages_and_the_safety_numbers():
    view = LiveView(port=0)
    positions = np.linspace(-1.0, 1.0, 14)
    joint_cdr = messages.joint_state(20_000_000, [f"j{i}" for i in range(14)], positions)
    safety = {"am_j_step": "0.125", "am_e_step": "nan", "status": "OK"}
    safety_cdr = messages.key_values(20_000_000, "acorn: safety", safety)

    def send() -> None:
        view.forward(topics.JOINT_STATES, joint_cdr, 20_000_000)
        view.forward(topics.SAFETY, safety_cdr, 20_000_000)
        view.publish_safety(safety)

    try:
        channels, got = asyncio.run(collect(view.port, {topics.JOINT_STATES, topics.SAFETY, SAFETY_VALUES_TOPIC}, send, 2))
    finally:
        view.close()
    assert_ros2_channel(channels[topics.JOINT_STATES], FORWARDED[topics.JOINT_STATES])
    decoded = messages.deserialize(got[topics.JOINT_STATES][0], FORWARDED[topics.JOINT_STATES])
    np.testing.assert_array_equal(decoded.position, positions)
    assert messages.values_of(messages.deserialize(got[topics.SAFETY][0], FORWARDED[topics.SAFETY]))["am_j_step"] == "0.125"
    numbers = json.loads(got[SAFETY_VALUES_TOPIC][0])
    assert numbers["am_j_step"] == 0.125 and numbers["am_e_step"] is None and numbers["status"] == "OK"
    assert not any(isinstance(v, float) and math.isnan(v) for v in numbers.values())
