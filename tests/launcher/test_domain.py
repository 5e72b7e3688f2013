"""Domain lock files: a private per-user folder, no links followed, mode 0600."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest

from acorn.errors import ConfigError
from acorn_ros.launcher import domain


@pytest.fixture
def lock_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    folder = tmp_path / "locks"
    monkeypatch.setattr(domain, "LOCK_DIR", folder)
    return folder


def test_lock_folder_is_private_and_lock_files_are_mode_0600(lock_dir: Path) -> None:
    with domain.lease_domain() as lease:
        lock = lock_dir / f"{lease.domain_id}.lock"
        assert stat.S_IMODE(os.stat(lock_dir).st_mode) == 0o700
        assert stat.S_IMODE(os.lstat(lock).st_mode) == 0o600


def test_the_default_lock_folder_is_per_user() -> None:
    assert domain.LOCK_DIR.name == f"acorn-ros-domains-{os.getuid()}"


def test_a_planted_link_as_lock_file_is_refused_not_followed(lock_dir: Path, tmp_path: Path) -> None:
    lock_dir.mkdir(mode=0o700)
    target = tmp_path / "victim"
    target.write_text("untouched")
    (lock_dir / "7.lock").symlink_to(target)
    with pytest.raises(ConfigError, match=r"7\.lock is a symbolic link; remove it"):
        domain.lease_domain(7)
    assert target.read_text() == "untouched"


def test_a_link_as_lock_folder_is_refused(lock_dir: Path, tmp_path: Path) -> None:
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir(mode=0o700)
    lock_dir.symlink_to(elsewhere)
    with pytest.raises(ConfigError, match="is not a private folder of this user"):
        domain.lease_domain(7)


def test_a_lock_folder_open_to_others_is_refused(lock_dir: Path) -> None:
    lock_dir.mkdir()
    lock_dir.chmod(0o777)
    with pytest.raises(ConfigError, match=r"mode 0700; found mode drwxrwxrwx"):
        domain.lease_domain(7)
