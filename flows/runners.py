"""The task runner a flow runs with, from the ``runner`` config group: ``serial`` (one thread) or
``dask`` (prefect-dask: a local cluster of ``runner.workers`` single-threaded worker processes,
or the existing cluster at ``runner.address``)."""
from __future__ import annotations

import os
from contextlib import contextmanager

from bigrasp.errors import InputError


def task_runner(runner: dict):
    kind = runner.get("kind", "serial")
    if kind == "serial":
        from prefect.task_runners import ThreadPoolTaskRunner

        return ThreadPoolTaskRunner(max_workers=1)
    if kind == "dask":
        try:
            from prefect_dask import DaskTaskRunner
        except ImportError as exc:
            raise InputError("runner=dask", "prefect-dask is not installed (pip install 'bigrasp[dask]')") from exc
        if runner.get("address"):
            return DaskTaskRunner(address=str(runner["address"]))
        _no_malloc_trim()
        return DaskTaskRunner(cluster_class="distributed.LocalCluster",
                              cluster_kwargs={"n_workers": int(runner.get("workers", 2)), "threads_per_worker": 1,
                                              "processes": True, "dashboard_address": None})
    raise InputError(f"runner.kind={kind}", "expected serial or dask")


def _no_malloc_trim() -> None:
    """Spawn local workers without distributed's ``MALLOC_TRIM_THRESHOLD_=65536`` (its default
    ``distributed.nanny.pre-spawn-environ``; the thread limits there stay). The low threshold makes
    glibc return freed memory to the OS after every large free, and torch's training loop allocates
    and frees big tensors at each step. Measured here: a torch forward/backward loop took 9.7 s with
    it and 7.9 s without, in a Dask worker and in a plain process alike."""
    import dask
    import distributed  # noqa: F401  (loads distributed's config defaults)

    env = dict(dask.config.get("distributed.nanny.pre-spawn-environ", {}))
    env.pop("MALLOC_TRIM_THRESHOLD_", None)
    dask.config.set({"distributed.nanny.pre-spawn-environ": env})


def torch_threads(runner: dict) -> int | None:
    """Torch threads per task: ``runner.torch_threads`` if set, else 1 on Dask workers (one task per
    core) and the process default when serial."""
    if runner.get("torch_threads"):
        return int(runner["torch_threads"])
    return 1 if runner.get("kind") == "dask" else None


@contextmanager
def worker_api(runner: dict, timeout: int = 90):
    """Point the local Dask workers at this process's Prefect API while the flow runs.

    A worker process does not inherit the in-process setting of an ephemeral server (the CLI's
    default) or of ``prefect_test_harness``, so without ``PREFECT_API_URL`` in its environment every
    worker started its own temporary Prefect server: here about 15 s of CPU at start and 60 % of a
    core after, on a 2-core machine where each worker should have a whole core. So with a local
    cluster and no API URL set, one temporary server is started here and the flow and all workers
    use it; the environment is restored afterwards. An existing cluster (``runner.address``) is left
    alone: its workers need a Prefect server they can reach (``PREFECT_API_URL``, README)."""
    if runner.get("kind") != "dask" or runner.get("address"):
        yield None
        return
    from prefect.settings import PREFECT_API_URL, temporary_settings

    url = PREFECT_API_URL.value()
    if not url:
        from prefect.server.api.server import SubprocessASGIServer

        server = SubprocessASGIServer()
        server.start(timeout=timeout)
        url = server.api_url
    old = os.environ.get("PREFECT_API_URL")
    os.environ["PREFECT_API_URL"] = url     # inherited by the worker processes the cluster spawns
    try:
        with temporary_settings(updates={PREFECT_API_URL: url}):
            yield url
    finally:
        if old is None:
            os.environ.pop("PREFECT_API_URL", None)
        else:
            os.environ["PREFECT_API_URL"] = old
