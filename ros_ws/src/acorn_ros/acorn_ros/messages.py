"""Conversions between ROS messages and the plain values the ``acorn`` core works with.

Key/value payloads (see ``acorn.topics``) travel as a diagnostic_msgs/DiagnosticArray holding
one DiagnosticStatus; numbers are written with ``repr`` so they round-trip exactly.
"""

from __future__ import annotations

from collections.abc import Mapping

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

NANOSECONDS_PER_SECOND = 1_000_000_000


def time_from_ns(stamp_ns: int) -> Time:
    """A builtin_interfaces/Time for a stamp in nanoseconds."""
    seconds, nanoseconds = divmod(int(stamp_ns), NANOSECONDS_PER_SECOND)
    return Time(sec=seconds, nanosec=nanoseconds)


def ns_from_time(stamp: Time) -> int:
    """Nanoseconds of a builtin_interfaces/Time."""
    return stamp.sec * NANOSECONDS_PER_SECOND + stamp.nanosec


def format_value(value: object) -> str:
    """The text form of one payload value: repr for floats (exact), str otherwise."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def key_values_message(
    name: str,
    values: Mapping[str, object],
    stamp_ns: int,
    *,
    level: bytes = DiagnosticStatus.OK,
    message: str = "",
    hardware_id: str = "acorn",
) -> DiagnosticArray:
    """A DiagnosticArray with one status named ``name`` carrying ``values``."""
    status = DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id)
    status.values = [KeyValue(key=key, value=format_value(value)) for key, value in values.items()]
    array = DiagnosticArray(status=[status])
    array.header.stamp = time_from_ns(stamp_ns)
    return array


def read_key_values(array: DiagnosticArray) -> dict[str, str]:
    """The key/value pairs of the first status of a DiagnosticArray."""
    if not array.status:
        return {}
    return {pair.key: pair.value for pair in array.status[0].values}
