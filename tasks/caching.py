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
import inspect
import json
from dataclasses import dataclass, field
from pathlib import Path

from prefect import task
from prefect.cache_policies import INPUTS, TASK_SOURCE, CachePolicy

from bigrasp.experiments.stage_cache import source_hash

__all__ = ["INPUTS", "TASK_SOURCE", "LibrarySource", "artifact_task", "file_task", "outputs_exist"]


@dataclass
class LibrarySource(CachePolicy):
    """Key on the source text of library modules/packages the task relies on."""

    modules: tuple[str, ...] = field(default_factory=tuple)

    def compute_key(self, task_ctx, inputs, flow_parameters, **kwargs) -> str | None:
        return source_digest(self.modules)


def source_digest(modules: tuple[str, ...], *extra: str) -> str:
    """Hash of the source of ``modules`` and the ``extra`` texts (the library's ``source_hash``)."""
    return source_hash(modules, *extra)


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
            # The files on disk must be the ones *these* inputs wrote: a run with other inputs
            # (another split, another size) may have overwritten them since Prefect cached this
            # key, so the key of the last writer is kept beside them and compared.
            key = _key(name, (specs, *args, source_digest(tuple(modules), inspect.getsource(fn))), kwargs)
            mark = Path(root) / ".task-keys" / f"{name}.key"
            last = mark.read_text().strip() if mark.is_file() else None
            fresh = not outputs_exist(root, specs, pattern, extra) or last != key
            runner = t.with_options(refresh_cache=True) if fresh else t
            result = runner(root, specs, *args, **kwargs)
            mark.parent.mkdir(parents=True, exist_ok=True)
            mark.write_text(key + "\n")
            return result

        call.task = t
        return call

    return decorate


def _key(name: str, args: tuple, kwargs: dict) -> str:
    blob = json.dumps([name, args, kwargs], sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def artifact_task(name: str, *modules: str):
    """A Prefect task that writes into its own folder ``<cache_dir>/<name>/<key>/``, the key a hash
    of its inputs and of the task's and library's source; it takes ``work: str`` (that folder,
    passed by the wrapper) and is served from Prefect's cache while the folder's ``done`` marker
    exists. The folder also holds the stage's checkpoints, so a killed run resumes where it stopped
    when started again with the same inputs and code -- and changed code never resumes from a
    checkpoint the old code wrote (the source is part of the folder's key)."""
    policy = INPUTS + TASK_SOURCE + LibrarySource(modules=tuple(modules))

    def decorate(fn):
        t = task(name=name, cache_policy=policy, persist_result=True)(fn)

        @functools.wraps(fn)
        def call(cache_dir: str, **kwargs):
            code = source_digest(tuple(modules), inspect.getsource(fn))
            work = Path(cache_dir) / name / _key(name, (code,), kwargs)
            work.mkdir(parents=True, exist_ok=True)
            done = work / "done"
            runner = t if done.exists() else t.with_options(refresh_cache=True)
            result = runner(work=str(work), **kwargs)
            done.write_text("ok\n")
            return result

        call.task = t
        return call

    return decorate
