"""Where the networks run: the ``device`` setting (``cpu``, ``cuda``, ``cuda:1``, ``auto``).

The learning stages and inference run inside :func:`on_device`, which makes the device torch's
default (``torch.set_default_device``) for the duration of the block and puts it back after. So
every network built, every tensor made by a factory (``torch.zeros``, ``torch.as_tensor`` of a
numpy array, ...) and every batch lands on that device without a ``device=`` at each of the ~40
creation sites. The rules the code keeps for this to hold:

* numpy → torch goes through ``torch.as_tensor`` (it honours the default device; ``from_numpy``
  always makes a CPU tensor);
* torch → numpy goes through ``.numpy(force=True)`` or ``.cpu()`` first;
* weights are saved from and loaded to the CPU (``torch.load(map_location="cpu")``), so a model
  set trained on a GPU loads on a machine without one.

On the CPU (the default) nothing is switched: ``set_default_device`` routes every torch call
through a Python function mode, and the CPU is torch's default already. The rules above are checked
by ``tests/unit/test_compute_device.py`` over the modules that run inside the block (a CPU-only
machine cannot run the CUDA path itself; no GPU was available when this was written).
"""
from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import torch

from bigrasp.errors import InputError


def resolve_device(name: str | torch.device | None) -> torch.device:
    """``torch.device`` for a ``device`` setting; ``auto`` (or None) is CUDA when one is present.

    Raises ``InputError`` naming the setting when CUDA is asked for and none is available, rather
    than failing deep inside the first training step."""
    text = "auto" if name is None else str(name).strip().lower()
    if text == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        dev = torch.device(text)
    except (RuntimeError, ValueError) as exc:
        raise InputError("config device", f"{name!r} is not a torch device (expected cpu, cuda, cuda:N or auto)") from exc
    if dev.type == "cuda":
        if not torch.cuda.is_available():
            raise InputError("config device", f"{name!r} asked for, but torch sees no CUDA device here "
                                       f"(torch {torch.__version__}); use device=cpu or device=auto")
        if dev.index is not None and dev.index >= torch.cuda.device_count():
            raise InputError("config device", f"{name!r}: only {torch.cuda.device_count()} CUDA device(s) present")
    elif dev.type not in ("cpu", "meta"):
        raise InputError("config device", f"{name!r} is not supported (expected cpu, cuda, cuda:N or auto)")
    return dev


@contextmanager
def on_device(name: str | torch.device | None) -> Iterator[torch.device]:
    """Make ``name`` (resolved by :func:`resolve_device`) torch's default device inside the block."""
    dev = resolve_device(name)
    previous = torch.get_default_device()
    if dev == previous:
        yield dev
        return
    torch.set_default_device(dev)
    try:
        yield dev
    finally:
        torch.set_default_device(previous)
