"""``acorn robot``: the policy, noise and monitor nodes in robot mode from one command, here with
the simulated ALOHA as the ros2_control robot (real processes, real DDS, the bags read back)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rclpy")

pytestmark = pytest.mark.ros
REPO = Path(__file__).resolve().parents[2]
REFERENCES = REPO / "checkpoints" / "references.safetensors"


def acorn(*args: str, env: dict[str, str], timeout: float = 240.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "acorn.cli", *args], env=env, capture_output=True, text=True, timeout=timeout)


def test_two_runs_on_the_simulated_robot_are_operated_recorded_and_scored(ros_env, tmp_path) -> None:
    from acorn.bag.episodes import read_episode_records

    bags = tmp_path / "bags"
    done = acorn("robot", "--sim", "--runs", "2", "--seed", "3", "--noise", "normal", "--references", str(REFERENCES),
                 "--bag-dir", str(bags), "--run-max-steps", "100", "--max-observation-age", "1.0",
                 "--logs", str(tmp_path / "logs"), env=ros_env)
    assert done.returncode == 0, done.stdout + done.stderr
    lines = [line for line in done.stdout.splitlines() if line.startswith("run ")]
    assert [line.split(":")[0] for line in lines] == ["run 0 seed 3", "run 1 seed 4"], done.stdout
    # The limit is checked on the node's 50 Hz timer: the first tick at or past 100 steps ends the
    # run, and says how many steps it really lasted (a tick late by a period under CI's load: 101).
    ended = [re.search(r"ended time_limit after (\d+) steps", line) for line in lines]
    assert all(end and 100 <= int(end[1]) <= 102 for end in ended), done.stdout
    assert all('"starved_ticks": 0' in line for line in lines), done.stdout
    assert "AM-J (all)" in done.stdout and "2 run(s) on a robot" in done.stdout, done.stdout
    records = read_episode_records(sorted(bags.iterdir()))
    assert [record.seed for record in records] == [3, 4]
    assert all(record.complete and not record.success_known for record in records)
    assert all(not np.allclose(record.commands, record.policy_actions) for record in records)  # NORMAL noise fired


@pytest.mark.parametrize(("args", "message"), [
    (["--runs", "1"], "the scripted expert plans from the simulator's object poses: use it with --sim"),
    (["--joint-map", "no_such_robot"], "no_such_robot"),
    (["--max-observation-age", "0"], "--max-observation-age must be > 0"),
    (["--policy", "no/such/checkpoint"], "does not exist"),
])
def test_bad_arguments_are_refused_before_any_node_starts(ros_env, args, message) -> None:
    done = acorn("robot", *args, env=ros_env, timeout=60.0)
    assert done.returncode == 2 and message in done.stderr, done.stdout + done.stderr
    assert "ready:" not in done.stdout
