"""Picking a free ROS_DOMAIN_ID, so runs and tests on one machine never see each other.

A domain is taken when (a) another process of this machine holds its lock file (an advisory
``flock`` in a per-user folder, released by the kernel when the holder exits, even on SIGKILL),
or (b) a DDS participant already uses it: Fast DDS (and every RTPS implementation) binds the
unicast metatraffic port ``7410 + 250 * domain`` for the first participant of the domain, so
if that UDP port cannot be bound, someone is talking in that domain.

The lock folder belongs to the user (``acorn-ros-domains-<uid>``, mode 0700, refused when it is a
link, someone else's, or open to others) and lock files are opened with ``O_NOFOLLOW`` and mode
0600: in a shared /tmp another user can neither hold our domains nor plant links for us to follow.
(Users still never share a domain: (b) covers everyone's DDS participants.)

A leased domain starts clean: the shared-memory files that killed participants left in it are
removed first (:mod:`acorn_ros.launcher.shm`).
"""

from __future__ import annotations

import errno
import fcntl
import os
import random
import socket
import stat
import tempfile
from dataclasses import dataclass
from pathlib import Path

from acorn.errors import ConfigError
from acorn_ros.launcher.shm import remove_zombies

#: Domains that are tried (0 is the ROS default that casual users share; above 101 the RTPS
#: ports run into Linux's ephemeral range).
DOMAIN_RANGE = range(1, 102)
LOCK_DIR = Path(tempfile.gettempdir()) / f"acorn-ros-domains-{os.getuid()}"


def discovery_port(domain_id: int) -> int:
    """RTPS unicast metatraffic port of participant 0 in ``domain_id`` (PB 7400, DG 250, d1 10)."""
    return 7400 + 250 * domain_id + 10


def port_is_free(port: int) -> bool:
    """True if a UDP socket can bind ``port`` on every interface (nobody holds it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        try:
            probe.bind(("0.0.0.0", port))
        except OSError as error:
            if error.errno in (errno.EADDRINUSE, errno.EACCES):
                return False
            raise
    return True


@dataclass
class DomainLease:
    """A ROS domain held by this process until :meth:`release` (or process exit)."""

    domain_id: int
    _lock_fd: int | None

    def release(self) -> None:
        """Give the domain back."""
        if self._lock_fd is not None:
            os.close(self._lock_fd)  # closing drops the flock
            self._lock_fd = None

    def __enter__(self) -> DomainLease:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


def _private_lock_dir(folder: Path) -> Path:
    """``folder``, created mode 0700 if missing; refused unless it is our own private folder."""
    try:
        folder.mkdir(mode=0o700, parents=True, exist_ok=True)
    except FileExistsError:  # a link or a file where the folder should be
        pass
    info = os.lstat(folder)
    if not stat.S_ISDIR(info.st_mode) or info.st_uid != os.getuid() or info.st_mode & 0o077:
        raise ConfigError(
            f"domain lock folder {folder} is not a private folder of this user (it must be a directory, "
            f"owned by uid {os.getuid()}, mode 0700; found mode {stat.filemode(info.st_mode)}, owner uid "
            f"{info.st_uid}); remove it and run again"
        )
    return folder


def _try_lock(domain_id: int) -> int | None:
    path = _private_lock_dir(LOCK_DIR) / f"{domain_id}.lock"
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o600)
    except OSError as error:
        if error.errno == errno.ELOOP:
            raise ConfigError(f"domain lock file {path} is a symbolic link; remove it and run again") from None
        raise
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        return None
    return fd


def lease_domain(preferred: int | None = None, *, check: bool = True) -> DomainLease:
    """Take a free ROS domain (``preferred`` if given, else the first free one from a random start).

    ``check=False`` with ``preferred``: use that domain as it is, busy or not (to watch a run with
    one's own tools, which already sit in the domain).

    Raises:
        ConfigError: ``preferred`` is outside 0..232 or (with ``check``) busy, or every domain is busy.
    """
    if preferred is not None:
        if not 0 <= preferred <= 232:
            raise ConfigError(f"ROS domain id must be in 0..232, got {preferred}")
        if not check:
            remove_zombies()  # segments only: the domain may be shared
            return DomainLease(preferred, None)
        fd = _try_lock(preferred)
        if fd is None or not port_is_free(discovery_port(preferred)):
            if fd is not None:
                os.close(fd)
            raise ConfigError(f"ROS domain {preferred} is in use; pick another or leave it out")
        remove_zombies(preferred)
        return DomainLease(preferred, fd)
    candidates = list(DOMAIN_RANGE)
    start = random.randrange(len(candidates))
    for domain_id in candidates[start:] + candidates[:start]:
        fd = _try_lock(domain_id)
        if fd is None:
            continue
        if port_is_free(discovery_port(domain_id)):
            remove_zombies(domain_id)
            return DomainLease(domain_id, fd)
        os.close(fd)
    raise ConfigError(f"no free ROS domain in {DOMAIN_RANGE.start}..{DOMAIN_RANGE.stop - 1}; stop other runs")
