"""acorn bench latency's table and plot from runs' outcomes (the runs themselves: docs/results/latency)."""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from acorn_ros.bench.latency import plot, table  # noqa: E402


def _result(latency: float, successes: list[bool], missed: list[int]) -> dict[str, object]:
    runs = [{"seed": 1000 + i, "success": ok, "starved_ticks": m, "steps": 400}
            for i, (ok, m) in enumerate(zip(successes, missed, strict=True))]
    return {"latency_ms": latency, "runs": runs, "relay_hold_median_ms": [50.2, 50.3, 50.4],
            "lead_steps": [4, 6], "replan_every": [19, 21]}


def test_the_table_counts_success_and_missed_steps_per_latency_and_the_plot_is_written(tmp_path: Path) -> None:
    results = [_result(0, [True, True, False, True], [0, 0, 0, 0]), _result(50, [True, False, False, True], [0, 3, 0, 1])]
    text = table(results)
    rows = text.splitlines()
    assert rows[2].startswith("| 0 ms | 3/4 | 0.30–0.95 | 0 / 1600 |")
    assert rows[3].startswith("| 50 ms | 2/4 | 0.15–0.85 | 4 / 1600 | 50.2, 50.3, 50.4 ms | 4–6 | 19–21 |")
    plot(results, tmp_path / "latency.png")
    assert (tmp_path / "latency.png").stat().st_size > 1000
