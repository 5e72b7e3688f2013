"""A new output folder that appears whole or not at all."""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from acorn.errors import AcornError


@contextmanager
def new_folder(target: Path, error: type[AcornError]) -> Iterator[Path]:
    """A temporary folder beside ``target``, renamed to ``target`` when the block succeeds.

    Raises ``error`` before the block when ``target`` exists (nothing is overwritten); on an
    exception the temporary folder is removed, so an interrupted write leaves nothing behind.
    Files get the permissions the umask allows (mkdtemp makes 0700, safetensors writes 0600).
    """
    if target.exists():
        raise error(f"{target} exists already, not overwriting (choose another output folder)")
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    try:
        yield staging
        umask = os.umask(0)
        os.umask(umask)
        for path in (staging, *staging.rglob("*")):
            path.chmod((0o777 if path.is_dir() else 0o666) & ~umask)
        staging.rename(target)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
