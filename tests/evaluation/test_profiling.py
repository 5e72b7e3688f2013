"""The node profiler's helpers: CPU time from /proc, profile summaries by named cost."""

from __future__ import annotations

import cProfile
import os
import time
from pathlib import Path

from acorn_ros.bench.profiling import cpu_seconds, cpu_table, node_summary


def test_cpu_seconds_of_this_process_grows_with_work() -> None:
    before = cpu_seconds(os.getpid())
    deadline = time.process_time() + 0.2
    while time.process_time() < deadline:
        pass
    assert cpu_seconds(os.getpid()) - before >= 0.1


def test_node_summary_names_the_profile_and_its_top_functions(tmp_path: Path) -> None:
    profile = cProfile.Profile()
    profile.enable()
    sum(i * i for i in range(200_000))
    profile.disable()
    path = tmp_path / "sim_bridge_node-1.prof"
    profile.dump_stats(path)
    text = node_summary(path, top=3)
    assert text.startswith("sim_bridge_node-1:") and "top own time:" in text
    assert len(text.splitlines()) >= 4


def test_cpu_table_bounds_the_rate_by_cores_over_cpu_per_step() -> None:
    text = cpu_table({"sim_bridge_node": 2.0, "safety_monitor_node": 2.0}, steps=100)
    assert "20.0 ms CPU / step" in text and "40.0 ms CPU / step" in text
    assert f"at most {100 / 4.0 * (os.cpu_count() or 1):.0f} steps/s" in text
