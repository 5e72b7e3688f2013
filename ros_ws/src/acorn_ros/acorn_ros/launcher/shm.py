"""Removing the shared-memory files Fast DDS leaves behind when a process is killed.

A Fast DDS participant keeps two kinds of files in ``/dev/shm``: segments
(``fastrtps_<16 hex>``, 64 MiB each with the stack's profile) and ports
(``fastrtps_port<udp port>``, plus ``sem.fastrtps_port<N>_mutex``). Each has a lock file
(``_el`` or ``_sl``) that its owner holds with ``flock`` while it lives, so the kernel drops the
lock when the owner dies, even on SIGKILL; the files stay. Killed nodes (the chaos soak, a
SIGKILLed sweep worker) leave them: segments fill ``/dev/shm`` (3.1 GB here after a day of
tests), and Fast DDS's own issues report participants that can no longer talk through a port
left by a process killed mid-write. This module removes files whose lock nobody holds, as
``fastdds shm clean`` does (not installed by the PyPI wheels), with two guards:

- only files of this user (``/dev/shm`` is sticky: others' files could not be removed anyway);
- only lock files older than :data:`MIN_AGE_S`, so a participant that is creating its files
  and has not locked them yet is never touched.

Ports are removed only for a domain the caller holds (:func:`acorn_ros.launcher.domain.lease_domain`
cleans the domain it leases); segments belong to no domain and are removed wherever found.
"""

from __future__ import annotations

import errno
import fcntl
import os
import re
import time
from pathlib import Path

SHM_DIR = Path("/dev/shm")
#: Lock files younger than this are left alone (their owner may not have locked them yet).
MIN_AGE_S = 30.0
_SEGMENT_LOCK = re.compile(r"^fastrtps_[0-9a-z]{16}_(el|sl)$")
_PORT_LOCK = re.compile(r"^fastrtps_port(\d{1,5})_(el|sl)$")
#: RTPS ports of a domain lie in [PB + DG * domain, PB + DG * (domain + 1)).
_PORT_BASE, _DOMAIN_GAIN = 7400, 250


def _unlocked(path: Path, now: float, min_age_s: float) -> bool:
    """True if ``path`` is this user's, old enough, and nobody holds its lock."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC)
    except OSError:
        return False
    try:
        info = os.fstat(fd)
        if info.st_uid != os.getuid() or now - info.st_mtime < min_age_s:
            return False
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as error:
            if error.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
                return False
            raise
        return True  # closing the descriptor drops our lock again
    finally:
        os.close(fd)


def _remove(paths: list[Path]) -> list[Path]:
    removed = []
    for path in paths:
        try:
            path.unlink()
        except FileNotFoundError:
            continue
        removed.append(path)
    return removed


def remove_zombies(domain_id: int | None = None, *, shm_dir: Path | None = None, min_age_s: float = MIN_AGE_S) -> list[Path]:
    """Remove the files of dead Fast DDS participants; return what was removed.

    Segments are removed wherever found; ports only those of ``domain_id`` (none when ``None``).
    ``shm_dir`` defaults to :data:`SHM_DIR`; lock files younger than ``min_age_s`` are kept; a
    folder that does not exist (not Linux) removes nothing.
    """
    shm_dir = SHM_DIR if shm_dir is None else shm_dir
    try:
        names = os.listdir(shm_dir)
    except FileNotFoundError:
        return []
    now = time.time()
    doomed: list[Path] = []
    ports: dict[str, list[Path]] = {}
    for name in names:
        lock = shm_dir / name
        if _SEGMENT_LOCK.match(name):
            if _unlocked(lock, now, min_age_s):
                doomed += [shm_dir / name[:-3], lock]
            continue
        port = _PORT_LOCK.match(name)
        if port is not None and domain_id is not None and (int(port.group(1)) - _PORT_BASE) // _DOMAIN_GAIN == domain_id:
            ports.setdefault(name[:-3], []).append(lock)
    for base, locks in ports.items():
        # a port may have an exclusive and a shared lock file: it is dead only when neither is held
        if all(_unlocked(lock, now, min_age_s) for lock in locks):
            doomed += [shm_dir / base, *locks, shm_dir / f"sem.{base}_mutex"]
    return _remove(doomed)
