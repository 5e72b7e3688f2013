"""`acorn bench stack` end to end on a small frame (slow: it brings the stack up twice)."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest


@pytest.mark.slow
@pytest.mark.ros
def test_bench_stack_prints_every_loop_its_ratio_and_cpu_and_the_realtime_period() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "acorn.cli", "bench", "stack", "--episodes", "1", "--image-size", "96", "128",
         "--no-record", "--realtime-steps", "20"],
        capture_output=True, text=True, timeout=300, check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    out = result.stdout
    bare = re.search(r"bare in-process loop\s+1\s+(\d+)\s+[\d.]+\s+([\d.]+)\s+[\d.]+\s+1/1", out)
    assert bare, out
    for loop in ("stock: a process per node", "composed fast path"):
        ros = re.search(rf"ROS lockstep, {loop} \(3 nodes, no recording\)\s+1\s+(\d+)\s+[\d.]+\s+([\d.]+)\s+[\d.]+\s+([\d.]+)\s+1/1", out)
        assert ros, out
        assert bare.group(1) == ros.group(1)  # the same episode, step for step
        assert float(ros.group(3)) > 0  # CPU per step was measured
        assert re.search(rf"ROS lockstep, {loop} \(3 nodes, no recording\): ratio to bare \d+\.\d\d .* ms per step above", out)
    assert re.search(r"real-time \(20 steps at 50 Hz, 3 nodes\): step period p50 [\d.]+ ms, p99 [\d.]+ ms", out)
