"""Removing the shared-memory files of dead Fast DDS participants, and nothing else.

Files are made in a temporary folder with the names Fast DDS gives them; a live owner is a lock
held on another open file description (flock conflicts between descriptions, even in one process).
"""

from __future__ import annotations

import fcntl
import os
import time
from pathlib import Path

import pytest

from acorn_ros.launcher import shm

OLD = time.time() - 3600


@pytest.fixture
def shm_dir(tmp_path: Path) -> Path:
    folder = tmp_path / "shm"
    folder.mkdir()
    return folder


def make(folder: Path, *names: str, old: bool = True) -> list[Path]:
    paths = []
    for name in names:
        path = folder / name
        path.write_bytes(b"x")
        if old:
            os.utime(path, (OLD, OLD))
        paths.append(path)
    return paths


def hold(path: Path) -> int:
    fd = os.open(path, os.O_RDONLY)
    fcntl.flock(fd, fcntl.LOCK_SH)
    return fd


def test_a_dead_segment_goes_and_a_live_one_stays(shm_dir: Path) -> None:
    dead = make(shm_dir, "fastrtps_0123456789abcdef", "fastrtps_0123456789abcdef_el")
    live = make(shm_dir, "fastrtps_fedcba9876543210", "fastrtps_fedcba9876543210_el")
    fd = hold(live[1])
    try:
        removed = shm.remove_zombies(shm_dir=shm_dir)
    finally:
        os.close(fd)
    assert sorted(removed) == sorted(dead)
    assert all(path.exists() for path in live) and not any(path.exists() for path in dead)


def test_a_young_unlocked_file_is_left_for_an_owner_that_has_not_locked_it_yet(shm_dir: Path) -> None:
    young = make(shm_dir, "fastrtps_0123456789abcdef", "fastrtps_0123456789abcdef_el", old=False)
    assert shm.remove_zombies(shm_dir=shm_dir) == []
    assert all(path.exists() for path in young)


def test_ports_go_only_for_the_given_domain_and_only_when_no_lock_is_held(shm_dir: Path) -> None:
    # domain 3: ports 8150..8399; domain 4 starts at 8400
    dead = make(shm_dir, "fastrtps_port8161", "fastrtps_port8161_el", "sem.fastrtps_port8161_mutex")
    half = make(shm_dir, "fastrtps_port8163", "fastrtps_port8163_el", "fastrtps_port8163_sl", "sem.fastrtps_port8163_mutex")
    other = make(shm_dir, "fastrtps_port8411", "fastrtps_port8411_el", "sem.fastrtps_port8411_mutex")
    fd = hold(half[2])  # a listener still holds the shared lock of 8163
    try:
        assert shm.remove_zombies(shm_dir=shm_dir) == []  # no domain: ports are never touched
        removed = shm.remove_zombies(3, shm_dir=shm_dir)
    finally:
        os.close(fd)
    assert sorted(removed) == sorted(dead)
    assert all(path.exists() for path in half + other)


def test_unrelated_files_and_a_missing_folder_are_left_alone(shm_dir: Path, tmp_path: Path) -> None:
    kept = make(shm_dir, "fastrtps_short_el", "other_0123456789abcdef_el", "fastrtps_port8161")
    assert shm.remove_zombies(3, shm_dir=shm_dir) == []
    assert all(path.exists() for path in kept)
    assert shm.remove_zombies(3, shm_dir=tmp_path / "absent") == []


def test_leasing_a_domain_removes_the_dead_ports_left_in_it(shm_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from acorn_ros.launcher import domain

    monkeypatch.setattr(shm, "SHM_DIR", shm_dir)
    monkeypatch.setattr(domain, "LOCK_DIR", tmp_path / "locks")
    port = domain.discovery_port(7) + 1  # a user-traffic port of domain 7
    dead = make(shm_dir, f"fastrtps_port{port}", f"fastrtps_port{port}_el")
    with domain.lease_domain(7):
        assert not any(path.exists() for path in dead)
