"""The sweep on Ray: a head started on loopback for the test, one Ray task per episode batch."""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from acorn.evaluation.worker import TOKEN_FILE, WorkerOptions, resolve_transfer

RAY = Path(sys.executable).parent / "ray"


def test_auto_transfer_is_shared_only_where_the_worker_reads_the_drivers_token(tmp_path: Path) -> None:
    (tmp_path / TOKEN_FILE).write_text("abc\n")
    assert resolve_transfer(WorkerOptions(out=tmp_path, transfer="auto", token="abc")) == "shared"
    assert resolve_transfer(WorkerOptions(out=tmp_path, transfer="auto", token="other")) == "bytes"
    assert resolve_transfer(WorkerOptions(out=tmp_path / "elsewhere", transfer="auto", token="abc")) == "bytes"
    assert resolve_transfer(WorkerOptions(out=tmp_path, transfer="bytes", token="abc")) == "bytes"


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


@pytest.fixture
def ray_head(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[str]:
    """``ray start --head`` on loopback (Ray itself advertises the machine's own address), token
    auth with a fresh token, stopped by signalling the process group it was started in."""
    pytest.importorskip("ray")
    if not RAY.exists():
        pytest.skip(f"no ray executable at {RAY}")
    port = _free_port()
    monkeypatch.setenv("RAY_AUTH_TOKEN", secrets.token_hex(32))
    monkeypatch.setenv("RAY_USAGE_STATS_ENABLED", "0")
    temp = Path("/tmp") / f"acorn-ray-{os.getpid()}-{port}"  # short: Ray's socket paths must fit 107 bytes
    start = subprocess.Popen(
        [str(RAY), "start", "--head", "--node-ip-address=127.0.0.1", f"--port={port}", "--num-cpus=2",
         "--include-dashboard=false", "--disable-usage-stats", f"--temp-dir={temp}"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True,
    )
    try:
        output, _ = start.communicate(timeout=120)
        if start.returncode != 0:
            pytest.fail(f"ray start failed ({start.returncode}):\n{output}")
        yield f"127.0.0.1:{port}"
    finally:
        for signum, wait_s in ((signal.SIGTERM, 3.0), (signal.SIGKILL, 5.0)):
            try:
                os.killpg(start.pid, signum)  # the head's daemons stay in the group ray start made
            except ProcessLookupError:
                break
            deadline = time.monotonic() + wait_s
            while time.monotonic() < deadline:
                try:
                    os.killpg(start.pid, 0)
                except ProcessLookupError:
                    break
                time.sleep(0.2)
        shutil.rmtree(temp, ignore_errors=True)


@pytest.mark.slow
@pytest.mark.ros
def test_a_ray_sweep_gathers_every_bag_and_result(ray_head: str, tmp_path: Path) -> None:
    from acorn.cli import main

    out = tmp_path / "sweep"
    code = main(["eval", "--policy", "expert=expert", "--noise", "light", "--episodes", "2", "--batch-size", "1",
                 "--workers", "2", "--backend", "ray", "--address", ray_head, "--ray-transfer", "bytes",
                 "--image-size", "120", "160", "--out", str(out), "--no-plots"])
    assert code == 0
    bags = sorted(p.name for p in (out / "bags" / "expert" / "light").iterdir())
    assert [b.split("_ep")[0] for b in bags] == ["expert_light_seed0", "expert_light_seed1"]
    ledger = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    assert sorted(e["seed"] for e in ledger) == [0, 1]
    assert all(e["valid"] and e["transfer"] == "bytes" for e in ledger), [
        (e["seed"], e["reason"], e.get("node_logs")) for e in ledger if not e["valid"]]
    document = json.loads((out / "report" / "scores.json").read_text())
    (group,) = document["scores"]["groups"]
    assert (group["episodes"], group["invalid"]) == (2, 0)
    assert "--backend ray" in document["command"]
