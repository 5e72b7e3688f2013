"""A small real sweep through the ROS stack (expert policy, small images), and its resume."""

from __future__ import annotations

import json
import os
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


def _restore_sigint() -> None:  # the child of a test runner may inherit SIGINT ignored
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_an_interrupted_sweep_stops_cleanly_and_resumes_the_cut_episodes(tmp_path: Path) -> None:
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "sweep"
    command = [str(Path(sys.executable).parent / "acorn"), "eval", "--policy", "expert=expert", "--noise", "normal",
               "--episodes", "2", "--batch-size", "2", "--workers", "1", "--image-size", "120", "160", "--out", str(out),
               "--no-plots"]
    child = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                             start_new_session=True, preexec_fn=_restore_sigint)
    lines = []
    try:
        assert child.stdout is not None
        for line in child.stdout:  # interrupt during the second episode
            lines.append(line)
            if line.startswith("[1/2]"):
                # [1/2] comes up to 0.5 s into the second episode (its bag check). A fixed wait of
                # 1.5 s here failed once in a fresh clone's CI with no bag cut (our guess, not
                # measured: the episode had already finished on the quiet machine): interrupt as
                # soon as its bag is being written instead.
                deadline = time.monotonic() + 30.0
                while not list(out.rglob("expert_normal_seed1_*/*.mcap")) and time.monotonic() < deadline:
                    time.sleep(0.02)
                time.sleep(0.2)  # a few steps into it
                os.killpg(child.pid, signal.SIGINT)  # what Ctrl-C does: the whole foreground group
                break
        rest, _ = child.communicate(timeout=60)
        lines.append(rest)
    finally:
        if child.poll() is None:
            os.killpg(child.pid, signal.SIGKILL)
    assert child.returncode == 130, "".join(lines)
    assert "interrupted; every stack was stopped" in "".join(lines)
    assert main(["eval", *command[2:]]) == 0  # resume
    moved = list((out / "aside").rglob("expert_normal_seed1_*.why.txt"))
    # The cut bag is refused either as incomplete or, when the cut fell inside a chunk, as
    # unreadable (the reader's counts disagree; seen once in a fresh clone's CI): never scored.
    why = moved[0].read_text() if len(moved) == 1 else ""
    assert len(moved) == 1 and ("incomplete" in why or "unreadable" in why), why
    state = scan_condition(out, "expert", "normal", [0, 1])
    assert sorted(state.done) == [0, 1] and state.moved == []


def test_a_checkpoint_that_would_not_load_makes_the_episodes_invalid_without_starting_a_node(tmp_path: Path) -> None:
    empty = tmp_path / "not_a_checkpoint"
    empty.mkdir()
    out = tmp_path / "sweep"
    code = main(["eval", "--policy", f"bad={empty}", "--noise", "normal", "--episodes", "2", "--workers", "1",
                 "--image-size", "120", "160", "--out", str(out), "--no-plots"])
    assert code == 1
    document = json.loads((out / "report" / "scores.json").read_text())
    assert [e["seed"] for e in document["invalid"]] == [0, 1]
    assert all("not_a_checkpoint is not a checkpoint folder: no readable config.json" in e["reason"]
               for e in document["invalid"])
    assert document["scores"]["groups"][0]["invalid"] == 2 and document["scores"]["groups"][0]["episodes"] == 0
    assert not list((out / "logs").rglob("*.log"))  # refused before any node started, and not retried


def test_a_task_reports_each_episode_after_its_bag_was_read_back_and_a_full_disk_never_as_valid(
    tmp_path: Path, small_disk
) -> None:
    # The worker reads an episode's bag back while the next one runs; the last episode's is read
    # after the loop. On a disk with room for one bag the second fails its recording: it must come
    # back invalid with the recorder's reason, the first valid with its bag.
    if not small_disk.real:
        pytest.skip("the nodes are separate processes: a full disk needs a real tmpfs (run as root)")
    from acorn.evaluation.plan import PolicyEntry, Task
    from acorn.evaluation.worker import WorkerOptions
    from acorn.launcher.config import RunConfig
    from acorn_ros.evaluation.worker import run_task

    out = tmp_path / "sweep"
    (out / "bags" / "expert").mkdir(parents=True)
    (out / "bags" / "expert" / "none").symlink_to(small_disk.path)
    options = WorkerOptions(out=out, stack=RunConfig(image_size=(96, 128), cpu_threads=1))
    result = run_task(Task(index=0, policy=PolicyEntry("expert", "expert"), noise="none", seeds=(0, 1)), options)
    first, second = result.outcomes[:2]
    assert first["seed"] == 0 and first["valid"] and first["bag"] and first["steps"] > 0, first
    assert second["seed"] == 1 and not second["valid"] and second["reason"].startswith("recording failed: "), second
    assert not any(entry["valid"] for entry in result.outcomes[1:]), result.outcomes
    assert sorted({entry["seed"] for entry in result.outcomes}) == [0, 1]


def test_a_killed_worker_costs_only_its_task_and_the_sweep_completes(tmp_path: Path) -> None:
    """Issue 30, defect 1: SIGKILL of one worker (the parent of a sim_bridge_node) after the
    first episode gave "0 episodes scored, 8 invalid" (BrokenProcessPool). Now the other
    worker's episodes stand, the killed task's seeds left are run on a fresh worker, and the
    sweep ends with every episode scored."""
    import signal
    import subprocess
    import sys

    import psutil

    out = tmp_path / "sweep"
    command = [str(Path(sys.executable).parent / "acorn"), "eval", "--policy", "expert=expert", "--noise", "normal",
               "--episodes", "8", "--batch-size", "2", "--workers", "2", "--max-steps", "60",
               "--image-size", "120", "160", "--out", str(out), "--no-plots"]
    child = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                             start_new_session=True, preexec_fn=_restore_sigint)
    lines: list[str] = []
    killed = None
    try:
        assert child.stdout is not None
        for line in child.stdout:
            lines.append(line)
            if killed is None and line.startswith("[1/8]"):
                workers = [p for p in psutil.Process(child.pid).children()
                           if "spawn_main" in " ".join(p.cmdline())
                           and any("sim_bridge" in " ".join(c.cmdline()) for c in p.children(recursive=True))]
                assert workers, "no worker with a stack found"
                killed = workers[0].pid
                os.kill(killed, signal.SIGKILL)
        child.wait(timeout=120)
    finally:
        if child.poll() is None:
            os.killpg(child.pid, signal.SIGKILL)
    text = "".join(lines)
    assert child.returncode == 0, text
    assert "worker process died (exit -9)" in text and "go to a fresh worker" in text
    assert "8 episodes scored, 0 invalid" in text
    state = scan_condition(out, "expert", "normal", list(range(8)))
    assert sorted(state.done) == list(range(8))

