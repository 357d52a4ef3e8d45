"""An exclusive inter-process lock on a file (``fcntl.flock``): workers that share a cache folder
(Dask workers, the per-object process pool) compute a shared entry once instead of writing it
twice at the same time."""
from __future__ import annotations

import fcntl
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def locked(path: str | Path):
    """Hold an exclusive lock on ``path`` (created, with its folder, if missing) for the block."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a+") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)
