"""Caching for tasks whose results are files.

A task is served from the cache only when its inputs, its own source and the source of the
library code it calls are unchanged, and every file it promised to write is still there. Prefect
computes cache keys before a task runs, so the file check cannot be part of the key (a missing
file would give a key that is never stored); instead a task whose files are missing is run with
``refresh_cache=True``, which recomputes it and stores the fresh result under the same key.
"""
from __future__ import annotations

import functools
import hashlib
import importlib
import json
from dataclasses import dataclass, field
from pathlib import Path

from prefect import task
from prefect.cache_policies import INPUTS, TASK_SOURCE, CachePolicy

__all__ = ["INPUTS", "TASK_SOURCE", "LibrarySource", "artifact_task", "file_task", "outputs_exist"]


@dataclass
class LibrarySource(CachePolicy):
    """Key on the source text of library modules/packages the task relies on."""

    modules: tuple[str, ...] = field(default_factory=tuple)

    def compute_key(self, task_ctx, inputs, flow_parameters, **kwargs) -> str | None:
        h = hashlib.sha256()
        for name in self.modules:
            origin = Path(importlib.import_module(name).__file__)
            files = sorted(origin.parent.rglob("*.py")) if origin.name == "__init__.py" else [origin]
            for f in files:
                h.update(f.read_bytes())
        return h.hexdigest()


def outputs_exist(root: str, specs: list, pattern: str, extra: tuple[str, ...] = ()) -> bool:
    ids = [s["id"] if isinstance(s, dict) else s for s in specs]
    paths = [Path(root) / pattern.format(id=i) for i in ids] + [Path(root) / e for e in extra]
    return all(p.exists() for p in paths)


def file_task(name: str, pattern: str, *modules: str, extra: tuple[str, ...] = ()):
    """A Prefect task over ``(root, specs, …)`` that writes ``root/pattern.format(id=…)`` per spec."""
    policy = INPUTS + TASK_SOURCE + LibrarySource(modules=tuple(modules))

    def decorate(fn):
        t = task(name=name, cache_policy=policy, persist_result=True)(fn)

        @functools.wraps(fn)
        def call(root: str, specs: list, *args, **kwargs):
            fresh = not outputs_exist(root, specs, pattern, extra)
            runner = t.with_options(refresh_cache=True) if fresh else t
            return runner(root, specs, *args, **kwargs)

        call.task = t
        return call

    return decorate


def _key(name: str, args: tuple, kwargs: dict) -> str:
    blob = json.dumps([name, args, kwargs], sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def artifact_task(name: str, *modules: str):
    """A Prefect task that writes into its own folder ``<cache_dir>/<name>/<key>/``, the key a hash
    of its inputs; it takes ``work: str`` (that folder, passed by the wrapper) and is served from
    Prefect's cache while the folder's ``done`` marker exists. The folder also holds the stage's
    checkpoints, so a killed run resumes where it stopped when started again with the same inputs."""
    policy = INPUTS + TASK_SOURCE + LibrarySource(modules=tuple(modules))

    def decorate(fn):
        t = task(name=name, cache_policy=policy, persist_result=True)(fn)

        @functools.wraps(fn)
        def call(cache_dir: str, **kwargs):
            work = Path(cache_dir) / name / _key(name, (), kwargs)
            work.mkdir(parents=True, exist_ok=True)
            done = work / "done"
            runner = t if done.exists() else t.with_options(refresh_cache=True)
            result = runner(work=str(work), **kwargs)
            done.write_text("ok\n")
            return result

        call.task = t
        return call

    return decorate
