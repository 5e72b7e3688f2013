"""A delaying relay: a simulated network link's one-way latency, in user space (this kernel has no
netem). Every message of each relayed topic is republished on its out topic ``delay_ms`` after it
arrived, untouched (its CDR bytes, so its stamp too), in arrival order
(:class:`acorn.robot.delay_line.DelayLine`). A tool, not part of the stack.

    python -m acorn_ros.tools.delay_relay --ros-args -p delay_ms:=50.0 \\
        -p relays:="['sensor_msgs/msg/JointState /joint_states /relayed/joint_states']"

Put it on the host of the node whose link is to be slowed and point that node at the out topics
(both directions: observations in, plans out). At SIGINT/SIGTERM it prints, per relay, how many
messages it held and the measured holds (median and p99 in ms): the latency a run got.
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from typing import Any

import numpy as np

from acorn.deploy.parameters import ParameterSpec, in_range
from acorn.robot.delay_line import DelayLine
from acorn_ros.qos import IMAGE_QOS, STATE_QOS
from acorn_ros.runtime import READY_MESSAGE, StackNode, declare_parameters, run_node

NODE_NAME = "delay_relay"
PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec("delay_ms", 0.0, "one-way delay added to every relayed message [ms]", in_range(0.0, 60_000.0)),
    ParameterSpec("relays", [""], "'<type> <in topic> <out topic>' per relay (type as sensor_msgs/msg/Image)"),
)


def _message_class(msgtype: str) -> Any:
    package, _msg, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


class DelayRelay(StackNode):
    """Relays each configured topic through its own delay line."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        declare_parameters(self, PARAMETERS)
        delay_s = float(self.get_parameter("delay_ms").value) / 1000.0
        self._lines: dict[str, DelayLine] = {}
        for spec in self.get_parameter("relays").value:
            if not spec.strip():
                continue
            msgtype, source, target = spec.split()
            message_class = _message_class(msgtype)
            qos = IMAGE_QOS if msgtype == "sensor_msgs/msg/Image" else STATE_QOS
            publisher = self.create_publisher(message_class, target, qos)
            line = self._lines[f"{source} -> {target}"] = DelayLine(delay_s)
            self.create_subscription(message_class, source, self._relay(line, publisher), qos, raw=True)
        self.get_logger().info(f"{READY_MESSAGE}: {len(self._lines)} relay(s), {delay_s * 1000:.1f} ms each: "
                               + "; ".join(self._lines))

    @staticmethod
    def _relay(line: DelayLine, publisher: Any) -> Any:
        def callback(data: bytes) -> None:
            line.push(lambda: publisher.publish(data))

        return callback

    def close(self) -> None:
        for name, line in self._lines.items():
            line.close()
            holds = np.array(line.holds_s) * 1000.0
            measured = f"hold median {np.median(holds):.1f} ms, p99 {np.percentile(holds, 99):.1f} ms" if holds.size else "none"
            print(f"{name}: {holds.size} message(s) relayed, {measured}", flush=True)


def main(args: Sequence[str] | None = None) -> int:
    return run_node(DelayRelay, args)


if __name__ == "__main__":
    raise SystemExit(main())
