"""`acorn bench stack` end to end on a small frame (slow: it brings the stack up twice)."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest


@pytest.mark.slow
@pytest.mark.ros
def test_bench_stack_prints_both_loops_their_ratio_and_the_realtime_period() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "acorn.cli", "bench", "stack", "--episodes", "1", "--image-size", "96", "128",
         "--no-record", "--realtime-steps", "20"],
        capture_output=True, text=True, timeout=300, check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    out = result.stdout
    bare = re.search(r"bare in-process loop\s+1\s+(\d+)\s+[\d.]+\s+([\d.]+)\s+1/1", out)
    ros = re.search(r"ROS stack, lockstep \(3 nodes, no recording\)\s+1\s+(\d+)\s+[\d.]+\s+([\d.]+)\s+1/1", out)
    assert bare and ros, out
    assert bare.group(1) == ros.group(1)  # the same episode, step for step
    assert re.search(r"ratio ROS/bare: \d+\.\d\d", out)
    assert re.search(r"real-time \(20 steps at 50 Hz, 3 nodes\): step period p50 [\d.]+ ms, p99 [\d.]+ ms", out)
