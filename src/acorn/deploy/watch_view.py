"""Text of ``acorn watch``: one compact line per live safety message, ROS-free.

A line reads (fields from :data:`acorn.deploy.monitoring.SAFETY_KEYS`)::

    [OK   ] ep 0 step  123 | AM-J 0.0123 (mean 0.0100) | AM-E 0.0045 m (mean 0.0040) | jump 0.010 | lat 12.3 ms age 0 ms | TDL -

followed by ``  ! <alerts>`` when the step has alerts. /diagnostics changes read
``[STALE] acorn: safety monitor: no step for 2.0 s``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

LEVEL_NAMES: dict[int, str] = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}


def _number(values: Mapping[str, str], key: str, fmt: str) -> str:
    try:
        value = float(values.get(key, "nan"))
    except ValueError:
        return "?"
    return "n/a" if math.isnan(value) else format(value, fmt)


def format_safety(values: Mapping[str, str]) -> str:
    """The line (and alert line, if any) of one safety message's key/values."""
    status = values.get("status", "?")
    tdl = values.get("tdl_outside", "") or "-"
    line = (
        f"[{status:<5}] ep {values.get('episode_id', '?')} step {values.get('step', '?'):>4} | "
        f"AM-J {_number(values, 'am_j_step', '.4f')} (mean {_number(values, 'am_j_mean', '.4f')}) | "
        f"AM-E {_number(values, 'am_e_step', '.4f')} m (mean {_number(values, 'am_e_mean', '.4f')}) | "
        f"jump {_number(values, 'chunk_jump', '.3f')} | "
        f"lat {_number(values, 'inference_latency_ms', '.1f')} ms age {_number(values, 'observation_age_ms', '.0f')} ms | "
        f"TDL {tdl}"
    )
    alerts = values.get("alerts", "")
    return f"{line}\n  ! {alerts}" if alerts else line


def format_diagnostic(level: int, name: str, message: str) -> str:
    """The line of one /diagnostics status."""
    return f"[{LEVEL_NAMES.get(level, str(level)):<5}] {name}: {message}"
