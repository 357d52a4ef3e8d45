"""Resumable training checkpoints on disk, loadable with ``torch.load(weights_only=True)``.

A checkpoint is one file ``<directory>/<name>.pt`` holding the latest saved state only. Writes are
atomic (a temporary file in the same folder, then ``os.replace``), so a training run killed in the
middle of a save leaves the previous checkpoint intact and never a half-written file.

Only tensors, numbers, strings, booleans, ``None``, lists/tuples and dicts with string keys survive
``weights_only=True`` loading; :func:`to_safe_state` converts numpy arrays and numpy scalars, which
is what trainers typically keep (``np.random`` state, metrics), and rejects anything else early.
"""
from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

from bigrasp.errors import InputError

EPOCH_KEY = "epoch"
SAVED_EPOCH_KEY = "saved_epoch"


def to_safe_state(value: Any, where: str = "state") -> Any:
    """Recursively convert ``value`` to types accepted by ``torch.load(weights_only=True)``."""
    if isinstance(value, torch.Tensor):
        return value.detach().cpu()
    if isinstance(value, np.ndarray):
        return torch.from_numpy(np.ascontiguousarray(value))
    if isinstance(value, np.generic):
        return value.item()
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, Mapping):
        return {_check_key(k, where): to_safe_state(v, f"{where}.{k}") for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_safe_state(v, f"{where}[{i}]") for i, v in enumerate(value)]
    raise InputError(where, f"cannot checkpoint a value of type {type(value).__name__}")


def _check_key(key: Any, where: str) -> Any:
    if isinstance(key, (str, int)):
        return key
    raise InputError(where, f"checkpoint dict keys must be str or int, got {type(key).__name__}")


class FileCheckpoint:
    """The latest training state of one run, stored at ``<directory>/<name>.pt``.

    ``save(state, epoch)`` stores ``state`` plus ``"saved_epoch": epoch`` and, unless ``state``
    already has its own ``"epoch"`` entry (kept as the caller wrote it, e.g. the BSPN trainer
    stores the next epoch to run), ``"epoch": epoch``. SSPN/CM trainers pass the last *completed*
    epoch and resume at ``loaded["epoch"] + 1``. ``load()`` returns the stored dict, or ``None``
    when nothing was saved yet.
    """

    def __init__(self, directory: str | Path, name: str) -> None:
        if not name or "/" in name or "\\" in name:
            raise InputError(name, "checkpoint name must be a non-empty file name")
        self.directory = Path(directory)
        self.name = name

    @property
    def path(self) -> Path:
        return self.directory / f"{self.name}.pt"

    def exists(self) -> bool:
        return self.path.is_file()

    def save(self, state: Mapping[str, Any], epoch: int) -> Path:
        """Atomically replace the checkpoint with ``state`` at ``epoch``."""
        payload = to_safe_state(dict(state))
        payload.setdefault(EPOCH_KEY, int(epoch))
        payload[SAVED_EPOCH_KEY] = int(epoch)
        self.directory.mkdir(parents=True, exist_ok=True)
        tmp = self.directory / f".{self.name}.pt.tmp{os.getpid()}"
        try:
            torch.save(payload, tmp)
            os.replace(tmp, self.path)  # atomic on POSIX and Windows within one folder
        finally:
            if tmp.exists():
                tmp.unlink()
        return self.path

    def load(self) -> dict[str, Any] | None:
        """The saved state (with its ``"epoch"``), or ``None`` if no checkpoint exists."""
        if not self.exists():
            return None
        try:
            return torch.load(self.path, map_location="cpu", weights_only=True)
        except Exception as exc:  # a corrupt or foreign file is a user-facing input problem
            raise InputError(self.path, f"unreadable checkpoint ({exc})") from exc

    def clear(self) -> None:
        """Delete the checkpoint, if any (a finished run need not resume)."""
        if self.exists():
            self.path.unlink()


def capture_rng_state() -> dict[str, Any]:
    """The global torch RNG state, for a checkpoint (numpy sampling in trainers is seeded per epoch)."""
    return {"torch": torch.get_rng_state()}


def restore_rng_state(state: Mapping[str, Any]) -> None:
    torch.set_rng_state(state["torch"])
