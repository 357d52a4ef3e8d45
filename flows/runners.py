"""The task runner a flow runs with, from the ``runner`` config group: ``serial`` (one thread) or
``dask`` (prefect-dask: a local cluster of ``runner.workers`` single-threaded worker processes,
or the existing cluster at ``runner.address``)."""
from __future__ import annotations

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
