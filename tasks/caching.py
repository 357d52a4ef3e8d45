"""Cache policies for tasks whose results are files.

A task is served from the cache only when its inputs, its own source, the source of the library
code it calls, and the presence of every file it promised to write are all unchanged. Deleting
an output file therefore re-runs the task; editing the object generator re-runs the mesh stage.
"""
from __future__ import annotations

import hashlib
import importlib
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from prefect.cache_policies import INPUTS, TASK_SOURCE, CachePolicy


@dataclass
class OutputsExist(CachePolicy):
    """Key on the existence of ``<inputs[root]>/<pattern.format(id=...)>`` for each input spec."""

    pattern: str = "{id}.npz"

    def compute_key(self, task_ctx, inputs: dict[str, Any], flow_parameters, **kwargs) -> str | None:
        root = Path(inputs.get("root", "."))
        ids = [s["id"] if isinstance(s, dict) else s for s in inputs.get("specs", [])]
        extra = [root / e for e in inputs.get("extra_outputs", [])]
        paths = [root / self.pattern.format(id=i) for i in ids] + extra
        if not all(p.exists() for p in paths):
            return uuid.uuid4().hex  # something is missing: never a cache hit
        return hashlib.sha256("|".join(map(str, paths)).encode()).hexdigest()


@dataclass
class LibrarySource(CachePolicy):
    """Key on the source text of library modules/packages the task relies on."""

    modules: tuple[str, ...] = field(default_factory=tuple)

    def compute_key(self, task_ctx, inputs, flow_parameters, **kwargs) -> str | None:
        h = hashlib.sha256()
        for name in self.modules:
            mod = importlib.import_module(name)
            origin = Path(mod.__file__)
            files = sorted(origin.parent.rglob("*.py")) if origin.name == "__init__.py" else [origin]
            for f in files:
                h.update(f.read_bytes())
        return h.hexdigest()


def file_cache(pattern: str, *modules: str) -> CachePolicy:
    return INPUTS + TASK_SOURCE + LibrarySource(modules=tuple(modules)) + OutputsExist(pattern=pattern)
