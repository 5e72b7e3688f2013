"""A small real sweep through the ROS stack (expert policy, small images), and its resume."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from acorn.cli import main
from acorn.evaluation.resume import scan_condition
from acorn.evaluation.statistics import wilson_interval

pytestmark = [pytest.mark.slow, pytest.mark.ros]


def test_a_real_sweep_gives_every_policy_the_same_noise_and_resumes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "sweep"
    argv = ["eval", "--policy", "a=expert", "--policy", "b=expert", "--noise", "heavy", "--episodes", "1",
            "--seed", "3", "--workers", "2", "--image-size", "120", "160", "--out", str(out), "--no-plots"]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "[2/2]" in printed and "throughput:" in printed
    a = scan_condition(out, "a", "heavy", [3]).done[3]
    b = scan_condition(out, "b", "heavy", [3]).done[3]
    assert a.complete and b.complete and a.length > 100
    # Same seed, same (deterministic) policy, same noise draws: the executed commands agree.
    np.testing.assert_array_equal(a.commands, b.commands)
    assert not np.array_equal(a.commands, a.policy_actions)  # heavy noise did fire
    report = (out / "report" / "report.md").read_text()
    assert "acorn eval --policy a=expert --policy b=expert --noise heavy --episodes 1 --seed 3" in report
    sr = "100.00" if a.success else "0.00"  # heavy noise may make the expert fail; both alike
    low, high = (100 * v for v in wilson_interval(int(a.success), 1))
    assert f"| SR (%) | Heavy | **{sr}** [{low:.2f}, {high:.2f}] | **{sr}** [{low:.2f}, {high:.2f}] |" in report
    assert a.success == b.success and "steps/s" in report
    document = json.loads((out / "report" / "scores.json").read_text())
    assert document["sweep"]["throughput"]["steps"] == a.length + b.length
    assert document["machine"]["logical_cores"] >= 1

    assert main(argv) == 0  # resume: nothing left to run
    assert "2 finished already, 0 to run" in capsys.readouterr().out
