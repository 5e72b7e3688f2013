"""The sweep driver with a stand-in backend: resume, verification of bags, invalid episodes."""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

import pytest

import acorn.evaluation.backends as backends
from acorn.errors import ConfigError
from acorn.evaluation.plan import PolicyEntry, Task
from acorn.evaluation.sweep import EXIT_INVALID, EXIT_OK, SweepConfig, run_sweep
from acorn.evaluation.worker import TaskResult, WorkerOptions
from acorn.launcher.config import RunConfig
from conftest import cut_bag, write_sweep_bag

POLICIES = (PolicyEntry("act", "expert"), PolicyEntry("acorn", "expert"))


def never_run(task: Task, options: WorkerOptions, progress: Any, cancel: Any) -> TaskResult:
    raise AssertionError("the fake backend runs no task")


class FakeBackend:
    """Writes a synthetic bag per seed where the monitor would, and reports outcomes like run_task."""

    def __init__(self, *, broken: dict[tuple[str, int], str] | None = None) -> None:
        self.tasks: list[Task] = []
        self.broken = broken or {}  # (label, seed) -> "died" | "cut"

    def __call__(self, tasks: list[Task], options: WorkerOptions, *, runner: Any, workers: int, on_result: Any,
                 on_progress: Any) -> None:
        assert runner is never_run  # the runner the sweep was given reaches the backend
        for task in tasks:
            self.tasks.append(task)
            result = TaskResult(task=task.name, stack_up_s=[1.0])
            for seed in task.seeds:
                bag = write_sweep_bag(options.out, task.policy.label, task.noise, seed, steps=20,
                                      success=seed % 2 == 0, episode_id=seed)
                fault = self.broken.get((task.policy.label, seed))
                if fault is not None:
                    cut_bag(bag)
                outcome = {"task": task.name, "policy": task.policy.label, "noise": task.noise, "seed": seed,
                           "valid": fault != "died", "success": seed % 2 == 0, "max_reward": 4, "steps": 20,
                           "wall_time_s": 0.5, "bag": str(bag),
                           "reason": "node sim_bridge_node died (exit -9)" if fault == "died" else "success"}
                on_progress(outcome)
                result.outcomes.append(outcome)
            on_result(task, result)


def _config(out: Path, episodes: int = 3, **changes: Any) -> SweepConfig:
    # Few bags: reading one costs ~0.5-1 s (the bag reader's pure-Python YAML of the QoS texts).
    values: dict[str, Any] = dict(out=out, policies=POLICIES[:1], noises=("normal",), episodes=episodes, seed=0,
                                  batch_size=10, stack=RunConfig(image_size=(120, 160)), plots=False)
    values.update(changes)
    return SweepConfig(**values)


def _sweep(monkeypatch: pytest.MonkeyPatch, config: SweepConfig, backend: FakeBackend) -> tuple[int, str]:
    monkeypatch.setattr(backends, "run_local", backend)
    stream = io.StringIO()
    code = run_sweep(config, runner=never_run, command="acorn eval test", out_stream=stream)
    return code, stream.getvalue()


def test_resume_runs_only_missing_and_half_written_episodes(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    for seed in (0, 1):
        write_sweep_bag(tmp_path, "act", "normal", seed, steps=20, success=seed % 2 == 0)
    cut_bag(write_sweep_bag(tmp_path, "act", "normal", 2, steps=20))
    backend = FakeBackend()
    code, output = _sweep(monkeypatch, _config(tmp_path, episodes=4, policies=POLICIES), backend)
    assert code == EXIT_OK
    ran = {(t.policy.label, t.seeds) for t in backend.tasks}
    assert ran == {("act", (2, 3)), ("acorn", (0, 1, 2, 3))}
    assert "moved aside" in output and list((tmp_path / "aside").rglob("act_normal_seed2_ep0000"))
    document = json.loads((tmp_path / "report" / "scores.json").read_text())
    assert [g["episodes"] for g in document["scores"]["groups"]] == [4, 4]


def test_a_finished_sweep_runs_nothing_again(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    _sweep(monkeypatch, _config(tmp_path), FakeBackend())
    again = FakeBackend()
    code, output = _sweep(monkeypatch, _config(tmp_path), again)
    assert code == EXIT_OK and again.tasks == []
    assert "3 finished already, 0 to run" in output


def test_an_episode_whose_node_died_is_reported_and_never_scored(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    code, output = _sweep(monkeypatch, _config(tmp_path), FakeBackend(broken={("act", 1): "died"}))
    assert code == EXIT_INVALID
    assert "invalid: act normal seed 1: node sim_bridge_node died" in output
    assert not list((tmp_path / "bags").rglob("act_normal_seed1_*"))  # its partial bag is aside
    document = json.loads((tmp_path / "report" / "scores.json").read_text())
    act = document["scores"]["groups"][0]
    assert (act["episodes"], act["invalid"]) == (2, 1)
    assert document["invalid"] == [{"policy": "act", "noise": "normal", "seed": 1,
                                    "reason": "node sim_bridge_node died (exit -9)"}]
    ledger = [json.loads(line) for line in (tmp_path / "episodes.jsonl").read_text().splitlines()]
    assert len(ledger) == 3 and sum(not e["valid"] for e in ledger) == 1


def test_an_episode_the_stack_called_valid_with_an_incomplete_bag_is_invalid(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    code, output = _sweep(monkeypatch, _config(tmp_path), FakeBackend(broken={("act", 2): "cut"}))
    assert code == EXIT_INVALID
    assert "invalid: act normal seed 2: bag act_normal_seed2_ep0002 incomplete" in output


def test_the_invalid_episode_is_redone_on_resume(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    _sweep(monkeypatch, _config(tmp_path), FakeBackend(broken={("act", 1): "died"}))
    again = FakeBackend()
    code, _ = _sweep(monkeypatch, _config(tmp_path), again)
    assert code == EXIT_OK and [(t.policy.label, t.seeds) for t in again.tasks] == [("act", (1,))]


def test_throughput_is_total_steps_over_wall_time(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    _sweep(monkeypatch, _config(tmp_path, episodes=2), FakeBackend())
    throughput = json.loads((tmp_path / "sweep.json").read_text())["last_run"]["throughput"]
    assert throughput["steps"] == 2 * 20 and throughput["episodes"] == 2
    assert throughput["steps_per_s"] == pytest.approx(throughput["steps"] / throughput["wall_s"])


def test_resuming_with_another_checkpoint_or_image_size_is_refused(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    _sweep(monkeypatch, _config(tmp_path, episodes=1), FakeBackend())
    with pytest.raises(ConfigError, match="image_size"):
        _sweep(monkeypatch, _config(tmp_path, episodes=1, stack=RunConfig(image_size=(480, 640))), FakeBackend())
    other = (PolicyEntry("act", str(tmp_path)),)
    with pytest.raises(ConfigError, match="policy act"):
        _sweep(monkeypatch, _config(tmp_path, episodes=1, policies=other), FakeBackend())


def test_more_episodes_extend_a_finished_sweep(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    _sweep(monkeypatch, _config(tmp_path, episodes=1), FakeBackend())
    again = FakeBackend()
    _sweep(monkeypatch, _config(tmp_path, episodes=2), again)
    assert [(t.policy.label, t.seeds) for t in again.tasks] == [("act", (1,))]


class DiskFillingBackend(FakeBackend):
    """Like FakeBackend, but the disk fills up just before the driver writes what came back."""

    def __init__(self, disk: Any, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.disk = disk

    def __call__(self, tasks: list[Task], options: WorkerOptions, *, runner: Any, workers: int, on_result: Any,
                 on_progress: Any) -> None:
        def fill_then(task: Task, result: TaskResult) -> None:
            self.disk.fill()
            on_result(task, result)

        super().__call__(tasks, options, runner=runner, workers=workers, on_result=fill_then, on_progress=on_progress)


def test_a_disk_that_fills_up_during_a_sweep_ends_it_with_one_error_naming_the_fix(
        monkeypatch: pytest.MonkeyPatch, small_disk: Any) -> None:
    from acorn.errors import OutputError

    backend = DiskFillingBackend(small_disk, broken={("act", 1): "died"})  # its bag is moved aside
    with pytest.raises(OutputError, match=r"cannot write .*No space left on device.*run the same command again"):
        _sweep(monkeypatch, _config(small_disk.path, episodes=2), backend)


def test_acorn_eval_on_a_full_disk_prints_one_line_and_no_traceback(
        small_disk: Any, capsys: pytest.CaptureFixture[str]) -> None:
    from acorn.cli import main

    small_disk.fill()
    code = main(["eval", "--policy", "act=expert", "--noise", "none", "--episodes", "1", "--out",
                 str(small_disk.path / "sweep")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("acorn eval: error: cannot write ") and "No space left on device" in err
    assert "Traceback" not in err and len(err.splitlines()) == 1


def test_resuming_after_the_checkpoint_changed_under_the_same_path_is_refused(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    checkpoint = tmp_path / "ckpt"
    checkpoint.mkdir()
    (checkpoint / "model.safetensors").write_bytes(b"first weights")
    policies = (PolicyEntry("act", str(checkpoint)),)
    _sweep(monkeypatch, _config(tmp_path / "out", episodes=1, policies=policies), FakeBackend())
    code, _ = _sweep(monkeypatch, _config(tmp_path / "out", episodes=1, policies=policies), FakeBackend())
    assert code == EXIT_OK  # same files: resumes
    (checkpoint / "model.safetensors").write_bytes(b"retrained weights")
    with pytest.raises(ConfigError, match="policy act: the checkpoint's files changed since its episodes ran"):
        _sweep(monkeypatch, _config(tmp_path / "out", episodes=1, policies=policies), FakeBackend())


def test_a_task_runs_with_every_sweep_option_the_worker_was_given(tmp_path: Path) -> None:
    from acorn.evaluation.worker import task_run_config

    stack = RunConfig(image_size=(96, 128), mode="realtime", max_steps=120, startup_timeout_s=30.0,
                      stall_timeout_s=20.0, cpu_threads=1)
    options = WorkerOptions(out=tmp_path, stack=stack)
    task = Task(index=0, policy=PolicyEntry("expert", "expert"), noise="light", seeds=(7, 8, 9))
    config = task_run_config(task, options, [8, 9], tmp_path / "bags")
    assert (config.policy, config.noise, config.seed, config.episodes) == ("expert", "light", 8, 2)
    assert (config.mode, config.image_size, config.max_steps, config.record) == ("realtime", (96, 128), 120, True)
    assert (config.bag_dir, config.startup_timeout_s, config.stall_timeout_s, config.cpu_threads) == (
        tmp_path / "bags", 30.0, 20.0, 1)
