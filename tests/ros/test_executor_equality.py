"""The fast path is an optimisation, not another behaviour (issue 27).

The same lockstep episodes run twice through ``acorn run``: once on the stock path (a process per
node, each spinning on rclpy's ``SingleThreadedExecutor``) and once on the fast path
(``--composed``: the sim, policy and noise nodes in one process on the lean executor with the
in-process hand-over, the monitor on the lean executor in its own). Both bags are read back with
rosbags (not our reader) and must hold the same messages on every topic, stamp for stamp and
field for field, and ``acorn score`` must give the same scores.

What may differ is what measures the wall clock, listed in :data:`WALL_CLOCK_FIELDS` with why,
and re-sends: in lockstep the sim re-sends the observation it waits on after ``resend_period`` of
silence (and the policy answers it again), which a busy machine makes happen on either path.
A re-send is a byte-identical copy of the previous message of its topic, so consecutive equal
messages are compared once; a re-sent message that differed would still fail the test.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from acorn import topics

ROOT = Path(__file__).resolve().parents[2]
SHIPPED_ACT = ROOT / "checkpoints" / "act_compact"
REFERENCES = ROOT / "checkpoints" / "references.safetensors"
RUN_TIMEOUT = 300

#: Fields measured on the wall clock (or counting re-sends), per message type: they describe how
#: fast this run was, not what the stack did.
WALL_CLOCK_FIELDS: dict[str, frozenset[str]] = {
    "acorn_interfaces/msg/PolicyStatus": frozenset({"inference_latency_ms"}),
    # A step's safety record carries the newest PolicyStatus the monitor has when it computes the
    # step (its latency and observation age: telemetry of how fast, not of what): which one that is
    # depends on arrival order across topics (a stress run found NaN, no status yet, on one path and
    # 0.0 on the other at step 1). level and alerts also hold the latency alert (a slow inference
    # raises WARN/ERROR): compared below with latency alerts taken out.
    "acorn_interfaces/msg/SafetyTerms": frozenset({"inference_latency_ms", "observation_age_ms", "level", "alerts"}),
    # the end event's counters of timing and re-sends, and the sent counts (which include re-sends)
    "acorn_interfaces/msg/EpisodeEvent": frozenset({"counter_values", "sent_counts"}),
}
#: End-event counters that do not depend on timing: they must be equal.
EXACT_COUNTERS = ("rejected_commands", "missed_commands", "sched_priority")


def _flat(value: Any, prefix: str = "") -> dict[str, Any]:
    """A rosbags message as {field path: value} (arrays as bytes, NaN as a string)."""
    if hasattr(value, "__dataclass_fields__"):
        out: dict[str, Any] = {}
        for name in value.__dataclass_fields__:
            if name != "__msgtype__":
                out.update(_flat(getattr(value, name), f"{prefix}{name}."))
        return out
    if isinstance(value, np.ndarray):
        return {prefix[:-1]: (value.dtype.str, value.tobytes())}
    if isinstance(value, list):
        out = {}
        for index, item in enumerate(value):
            out.update(_flat(item, f"{prefix}{index}."))
        return out
    if isinstance(value, float) and value != value:
        return {prefix[:-1]: "nan"}
    return {prefix[:-1]: value}


def read_bag(folder: Path) -> dict[str, list[tuple[str, dict[str, Any]]]]:
    """Per topic: (type, fields) of each message in recording order, a re-send (a byte-identical
    copy of the topic's previous message) kept once."""
    from rosbags.highlevel import AnyReader

    messages: dict[str, list[tuple[str, dict[str, Any]]]] = {}
    raws: dict[str, bytes] = {}
    with AnyReader([folder]) as reader:
        for connection, _, raw in reader.messages():
            if raws.get(connection.topic) == bytes(raw):
                continue
            raws[connection.topic] = bytes(raw)
            fields = _flat(reader.deserialize(raw, connection.msgtype))
            messages.setdefault(connection.topic, []).append((connection.msgtype, fields))
    return messages


def _without_timing_alerts(alerts: str) -> list[str]:
    """The alerts but those on the newest status's latency and observation age."""
    return [part for part in re.split(r";\s*", alerts)
            if part and "latency" not in part and "observation_age" not in part]


def assert_same_bags(stock: Path, fast: Path) -> None:
    a, b = read_bag(stock), read_bag(fast)
    assert sorted(a) == sorted(b), "different topics recorded"
    for topic in a:
        assert len(a[topic]) == len(b[topic]), f"{topic}: {len(a[topic])} vs {len(b[topic])} messages"
        for index, ((type_a, fields_a), (type_b, fields_b)) in enumerate(zip(a[topic], b[topic], strict=True)):
            assert type_a == type_b
            skipped = WALL_CLOCK_FIELDS.get(type_a, frozenset())

            def kept(fields: dict[str, Any], skipped: frozenset[str] = skipped) -> dict[str, Any]:
                return {k: v for k, v in fields.items() if k.split(".")[0] not in skipped}

            assert kept(fields_a) == kept(fields_b), f"{topic} message {index} differs"
            if type_a.endswith("/SafetyTerms"):
                assert _without_timing_alerts(fields_a["alerts"]) == _without_timing_alerts(fields_b["alerts"])
            if type_a.endswith("/EpisodeEvent") and fields_a["event"] == fields_b["event"]:
                counters = [{name: values for name, values in _counters(fields).items() if name in EXACT_COUNTERS}
                            for fields in (fields_a, fields_b)]
                assert counters[0] == counters[1], f"{topic} message {index}: counters differ"


def _counters(fields: dict[str, Any]) -> dict[str, float]:
    names = [fields[f"counter_names.{i}"] for i in range(sum(k.startswith("counter_names.") for k in fields))]
    values = np.frombuffer(fields["counter_values"][1], dtype=fields["counter_values"][0]) if names else []
    return dict(zip(names, map(float, values), strict=True))


def run_episodes(tmp_path: Path, name: str, extra: list[str]) -> tuple[Path, str]:
    bags = tmp_path / name / "bags"
    command = [sys.executable, "-m", "acorn.cli", "run", "--policy", str(SHIPPED_ACT), "--episodes", "2", "--seed", "4",
               "--noise", "normal", "--max-steps", "120", "--image-size", "96", "128",
               "--references", str(REFERENCES), "--bag-dir", str(bags), "--log-dir", str(tmp_path / name / "logs"), *extra]
    done = subprocess.run(command, capture_output=True, text=True, timeout=RUN_TIMEOUT, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    logs = "\n".join(path.read_text() for path in sorted((tmp_path / name / "logs").glob("*.log")))
    return bags, logs


@pytest.mark.slow
@pytest.mark.ros
def test_the_fast_path_records_what_the_stock_executors_record(tmp_path: Path) -> None:
    from acorn_ros.runtime import EXECUTOR_LOG

    stock_bags, stock_logs = run_episodes(tmp_path, "stock", [])
    fast_bags, fast_logs = run_episodes(tmp_path, "fast", ["--composed"])
    # which executor ran: every node of the stock run on rclpy's, every node of the fast run on the lean one
    assert stock_logs.count(f"{EXECUTOR_LOG}stock (SingleThreadedExecutor)") == 4
    assert fast_logs.count(f"{EXECUTOR_LOG}lean (LeanExecutor)") == 4 and "SingleThreadedExecutor" not in fast_logs
    stock = sorted(path.parent for path in stock_bags.glob("*/metadata.yaml"))
    fast = sorted(path.parent for path in fast_bags.glob("*/metadata.yaml"))
    assert [p.name for p in stock] == [p.name for p in fast] and len(stock) == 2
    for one, other in zip(stock, fast, strict=True):
        assert_same_bags(one, other)
    scores = []
    for bags in (stock_bags, fast_bags):
        done = subprocess.run([sys.executable, "-m", "acorn.cli", "score", str(bags), "--references", str(REFERENCES),
                               "--json"], capture_output=True, text=True, timeout=120, check=False)
        assert done.returncode == 0, done.stdout + done.stderr
        scores.append(json.loads(done.stdout)["groups"])
    assert scores[0] == scores[1]
    assert any(topic == topics.in_namespace(topics.POLICY_CHUNK, topics.NAMESPACE)
               for topic in read_bag(stock[0])), "the policy's chunks were not recorded"
