"""A file cache for pipeline stages: ``<cache_dir>/<stage>/<key>/`` holds a stage's files and a
``result.json``; the key is a hash of the stage's config, its upstream keys and the source of the
library code it runs. Concurrent processes computing the same stage (two Dask workers running two
variants that share an SSPN) serialise on an ``fcntl`` lock, so the stage is computed once."""
from __future__ import annotations

import hashlib
import importlib
import json
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

from bigrasp.file_lock import locked

CODE = ("bigrasp.nets", "bigrasp.training", "bigrasp.losses", "bigrasp.physics", "bigrasp.model_set",
        "bigrasp.compute_device", "bigrasp.experiments.stages")


def source_hash(modules: Iterable[str] = CODE, *extra: str) -> str:
    """sha256 (16 hex digits) of the source files of ``modules`` (a package: every ``.py`` under
    it), then of the ``extra`` texts."""
    h = hashlib.sha256()
    for name in modules:
        origin = Path(importlib.import_module(name).__file__)
        files = sorted(origin.parent.rglob("*.py")) if origin.name == "__init__.py" else [origin]
        for f in files:
            h.update(f.read_bytes())
    for text in extra:
        h.update(text.encode())
    return h.hexdigest()[:16]


def numeric_env() -> dict:
    """What changes a training result besides config, data and code: torch's intra-op thread count
    sets the order of floating-point reductions. Measured: the first BSPN epoch's loss is 0.80067
    with 1 thread and 0.80744 with 2 on the same inputs, and the quick profile's test BCACR ended
    at 0.668 and 0.641. Training stages put this in their cache keys, so a Dask worker (1 thread)
    never serves a serial run (2 threads) a model it did not train, and each run's result is
    reproducible for its own thread count."""
    import torch

    return {"torch_threads": torch.get_num_threads()}


def stage_key(stage: str, *parts) -> str:
    blob = json.dumps([stage, *parts], sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


@dataclass
class StageCache:
    """``run(stage, parts, fn)`` returns ``fn(work_dir)``'s JSON-able dict, computed at most once per key."""

    cache_dir: str | Path
    code: str = ""

    def __post_init__(self) -> None:
        self.cache_dir = Path(self.cache_dir)
        self.code = self.code or source_hash()
        self.computed: list[str] = []   # stages this instance computed (the rest came from the cache)

    def run(self, stage: str, parts: list, fn: Callable[[Path], dict]) -> tuple[str, dict]:
        key = stage_key(stage, self.code, *parts)
        work = self.cache_dir / stage / key
        result = work / "result.json"
        with locked(self.cache_dir / stage / f"{key}.lock"):
            if result.is_file():
                return key, json.loads(result.read_text())
            work.mkdir(parents=True, exist_ok=True)
            out = fn(work)
            tmp = result.with_suffix(".tmp")
            tmp.write_text(json.dumps(out, default=str))
            tmp.replace(result)
            self.computed.append(stage)
            return key, out
