"""acorn bench monitor runs and checks the monitor's answers against brute force."""

from __future__ import annotations

import pytest

from acorn.cli import main


def test_bench_monitor_prints_both_methods_and_agrees(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "monitor", "--rows", "2000", "--queries", "50", "--brute-queries", "20",
                 "--skip-recorder"]) == 0
    out = capsys.readouterr().out
    assert "monitor (numba)" in out and "cKDTree.query" in out and "brute-force numpy" in out
    assert "monitor = brute force on 20/20 steps (bit-equal, same indices)" in out
