"""Caching for tasks whose results are files.

A task is served from the cache only when its inputs, its own source and the source of the
library code it calls are unchanged, and every file it promised to write is still there and was
written by those inputs and that code. Prefect computes cache keys before a task runs, so these
checks cannot be part of its key (a missing file would give a key that is never stored): the
wrappers make them and run a stale task with ``refresh_cache=True``, which recomputes it and stores
the fresh result. The source is hashed once per call, by the wrapper (``source_hash``): in
``file_task`` it is part of the writer's mark kept beside the files, in ``artifact_task`` part of
the work folder, which is itself an input of the Prefect key.
"""
from __future__ import annotations

import functools
import hashlib
import inspect
import json
from pathlib import Path

from prefect import task
from prefect.cache_policies import INPUTS, TASK_SOURCE

from bigrasp.experiments.stage_cache import numeric_env, source_hash

__all__ = ["INPUTS", "TASK_SOURCE", "artifact_task", "file_task", "outputs_exist"]


def _code(fn, modules: tuple[str, ...]) -> str:
    """Hash of the task's own source and of the library modules it relies on."""
    return source_hash(modules, inspect.getsource(fn))


def outputs_exist(root: str, specs: list, pattern: str, extra: tuple[str, ...] = ()) -> bool:
    ids = [s["id"] if isinstance(s, dict) else s for s in specs]
    paths = [Path(root) / pattern.format(id=i) for i in ids] + [Path(root) / e for e in extra]
    return all(p.exists() for p in paths)


def file_task(name: str, pattern: str, *modules: str, extra: tuple[str, ...] = ()):
    """A Prefect task over ``(root, specs, …)`` that writes ``root/pattern.format(id=…)`` per spec.

    A stage that reads an earlier stage's files passes that stage's ``stage_key`` (in every dict
    result) as ``upstream=``: its own key then changes whenever anything before it changed (more
    points sampled, an edited mesh), not only its own arguments."""
    def decorate(fn):
        t = task(name=name, cache_policy=INPUTS, persist_result=True)(fn)

        @functools.wraps(fn)
        def call(root: str, specs: list, *args, upstream: str = "", **kwargs):
            # The files on disk must be the ones *these* inputs wrote: a run with other inputs
            # (another split, another size) may have overwritten them since Prefect cached this
            # key, so the key of the last writer is kept beside them and compared.
            key = _key(name, (specs, *args, _code(fn, modules), upstream), kwargs)
            mark = Path(root) / ".task-keys" / f"{name}.key"
            last = mark.read_text().strip() if mark.is_file() else None
            fresh = not outputs_exist(root, specs, pattern, extra) or last != key
            runner = t.with_options(refresh_cache=True) if fresh else t
            if fresh and mark.is_file():
                mark.unlink()          # an interrupted re-run must not leave its files under the old mark
            result = runner(root, specs, *args, **kwargs)
            mark.parent.mkdir(parents=True, exist_ok=True)
            mark.write_text(key + "\n")
            return {**result, "stage_key": key} if isinstance(result, dict) else result

        call.task = t
        return call

    return decorate


def _key(name: str, args: tuple, kwargs: dict) -> str:
    blob = json.dumps([name, args, kwargs], sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def work_folder(cache_dir: str, name: str, code: str, kwargs: dict) -> Path:
    """``<cache_dir>/<name>/<key>``: the key hashes the inputs, the code and ``numeric_env`` (the
    torch thread count changes trained weights)."""
    return Path(cache_dir) / name / _key(name, (code, numeric_env()), kwargs)


def artifact_task(name: str, *modules: str, unkeyed: tuple[str, ...] = ()):
    """A Prefect task that writes into its own folder ``<cache_dir>/<name>/<key>/``, the key a hash
    of its inputs and of the task's and library's source; it takes ``work: str`` (that folder,
    passed by the wrapper) and is served from Prefect's cache while the folder's ``done`` marker
    exists. The folder also holds the stage's checkpoints, so a killed run resumes where it stopped
    when started again with the same inputs and code -- and changed code never resumes from a
    checkpoint the old code wrote (the source is part of the folder's key). The arguments named in
    ``unkeyed`` reach the task but not its key: where to read an input whose content another
    argument already stands for (a folder whose files a fingerprint hashes)."""
    def decorate(fn):
        policy = INPUTS
        for arg in unkeyed:
            policy = policy - arg
        t = task(name=name, cache_policy=policy, persist_result=True)(fn)   # ``work`` carries the code

        @functools.wraps(fn)
        def call(cache_dir: str, **kwargs):
            keyed = {k: v for k, v in kwargs.items() if k not in unkeyed}
            work = work_folder(cache_dir, name, _code(fn, modules), keyed)
            work.mkdir(parents=True, exist_ok=True)
            done = work / "done"
            runner = t if done.exists() else t.with_options(refresh_cache=True)
            result = runner(work=str(work), **kwargs)
            done.write_text("ok\n")
            return result

        call.task = t
        return call

    return decorate
