"""Fixtures every test folder may use: a small disk that fills up."""

from __future__ import annotations

import errno
import os
import pathlib
import shutil
import subprocess
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

SMALL_DISK_BYTES = 3 * 2**20


@dataclass
class SmallDisk:
    """A 3 MiB file system at ``path``: a real tmpfs as root, else writes under it fail past 3 MiB."""

    path: Path
    real: bool
    _used: list[int]

    def fill(self) -> None:
        """Leave (almost) no byte free."""
        if self.real:
            with open(self.path / "filler", "wb") as handle:
                try:
                    while True:
                        handle.write(b"\0" * 65536)
                        handle.flush()
                except OSError as error:
                    assert error.errno == errno.ENOSPC
        else:
            self._used[0] = SMALL_DISK_BYTES


def _no_space(path: object) -> OSError:
    return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))


@pytest.fixture
def small_disk(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[SmallDisk]:
    folder = tmp_path / "small_disk"
    folder.mkdir()
    if os.geteuid() == 0 and shutil.which("mount"):
        subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={SMALL_DISK_BYTES}", "tmpfs", str(folder)], check=True)
        try:
            yield SmallDisk(folder, True, [0])
        finally:
            subprocess.run(["umount", "-l", str(folder)], check=False)
        return
    # Not root: the writes the code under test makes (os.write, Path.open / write_text) raise ENOSPC
    # once 3 MiB went to files under the folder, and disk_usage reports what is left.
    used = [0]
    root = str(folder.resolve())
    real_write, real_open, real_write_text = os.write, pathlib.Path.open, pathlib.Path.write_text
    real_usage = shutil.disk_usage

    def under(path: object) -> bool:
        return str(Path(str(path)).resolve()).startswith(root)

    def charge(path: object, size: int) -> None:
        if used[0] + size > SMALL_DISK_BYTES:
            used[0] = SMALL_DISK_BYTES  # as on a real disk, the failed write took what was left
            raise _no_space(path)
        used[0] += size

    def write(fd: int, data: Any) -> int:
        target = os.readlink(f"/proc/self/fd/{fd}") if os.path.exists(f"/proc/self/fd/{fd}") else ""
        if target and under(target):
            charge(target, len(data))
        return real_write(fd, data)

    def open_(self: pathlib.Path, mode: str = "r", *args: Any, **kwargs: Any) -> Any:
        if under(self) and any(c in mode for c in "wax+"):
            charge(self, 1)
        return real_open(self, mode, *args, **kwargs)

    def write_text(self: pathlib.Path, data: str, *args: Any, **kwargs: Any) -> int:
        if under(self):
            charge(self, len(data.encode()))
        return real_write_text(self, data, *args, **kwargs)

    def disk_usage(path: Any) -> Any:
        usage = real_usage(path)
        if under(path):
            return type(usage)(SMALL_DISK_BYTES, used[0], SMALL_DISK_BYTES - used[0])
        return usage

    monkeypatch.setattr(os, "write", write)
    monkeypatch.setattr(pathlib.Path, "open", open_)
    monkeypatch.setattr(pathlib.Path, "write_text", write_text)
    monkeypatch.setattr(shutil, "disk_usage", disk_usage)
    yield SmallDisk(folder, False, used)
