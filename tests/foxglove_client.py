"""A minimal Foxglove websocket client for the tests (the ws-protocol spec, subprotocol
foxglove.sdk.v1): wait for the channels to be advertised, subscribe, collect message frames."""

from __future__ import annotations

import asyncio
import json
import struct
from collections.abc import Callable

import websockets

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01  # binary opcode: u32 subscription id, u64 log time, payload


async def collect(
    port: int, wanted: set[str], send: Callable[[], None], count: int
) -> tuple[dict[str, dict], dict[str, list[bytes]]]:
    """The advertised channels by topic, and the payloads received per topic of ``wanted`` once
    each has ``count``; ``send()`` publishes a round."""
    received: dict[str, list[bytes]] = {topic: [] for topic in wanted}
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL]) as socket:
        channels: dict[str, dict] = {}
        while set(channels) < wanted:
            frame = await asyncio.wait_for(socket.recv(), 10)
            if isinstance(frame, str) and json.loads(frame)["op"] == "advertise":
                channels.update({c["topic"]: c for c in json.loads(frame)["channels"]})
        subscriptions = {index: topic for index, topic in enumerate(sorted(wanted), start=1)}
        await socket.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": index, "channelId": channels[topic]["id"]} for index, topic in subscriptions.items()]}))
        # send() again until enough came: the subscription takes effect a little after it is sent
        deadline = asyncio.get_running_loop().time() + 20
        while min(len(v) for v in received.values()) < count:
            assert asyncio.get_running_loop().time() < deadline, {t: len(v) for t, v in received.items()}
            send()
            try:
                while True:
                    frame = await asyncio.wait_for(socket.recv(), 0.3)
                    if isinstance(frame, bytes) and frame[0] == MESSAGE_DATA:
                        subscription, _log_time = struct.unpack_from("<IQ", frame, 1)
                        received[subscriptions[subscription]].append(frame[13:])
            except TimeoutError:
                pass
    return channels, received


def assert_ros2_channel(channel: dict, msgtype: str) -> None:
    """A channel carrying ROS 2 CDR that Foxglove can decode from its ros2msg schema."""
    assert (channel["encoding"], channel["schemaName"], channel["schemaEncoding"]) == ("cdr", msgtype, "ros2msg"), channel
