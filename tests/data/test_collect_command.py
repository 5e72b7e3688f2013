"""`acorn collect` as a process: refusals come before the progress bar, and the exit is clean."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest


def _collect(out: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    command = [sys.executable, "-m", "acorn.cli", "collect", "--episodes", "1", "--workers", "1",
               "--image-size", "48", "64", "--out", str(out), *extra]
    return subprocess.run(command, capture_output=True, text=True, timeout=120)


def test_an_existing_output_folder_is_refused_before_any_progress_bar(tmp_path: Path) -> None:
    (tmp_path / "ds").mkdir()
    (tmp_path / "ds" / "notes.txt").write_text("mine")
    result = _collect(tmp_path / "ds")
    assert result.returncode == 2
    assert result.stderr == f"acorn collect: error: {tmp_path / 'ds'} exists already, not overwriting (pass --overwrite)\n"
    assert [p.name for p in (tmp_path / "ds").iterdir()] == ["notes.txt"]


@pytest.mark.slow  # ~6 s: plans, renders and encodes one 400-step episode
def test_collect_ends_without_exception_ignored_at_interpreter_exit(tmp_path: Path) -> None:
    result = _collect(tmp_path / "ds", "--no-progress")
    assert result.returncode == 0, result.stderr
    assert "Exception ignored" not in result.stderr and "Traceback" not in result.stderr
