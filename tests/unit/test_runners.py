"""The Dask task runner spawns its local workers without distributed's malloc-trim threshold."""
import dask
import distributed  # noqa: F401

from flows.runners import task_runner


def test_local_dask_runner_drops_malloc_trim_but_keeps_thread_limits():
    key = "distributed.nanny.pre-spawn-environ"
    before = dask.config.get(key)
    assert "MALLOC_TRIM_THRESHOLD_" in before          # distributed's default, the slow one
    try:
        task_runner({"kind": "dask", "workers": 2})
        env = dask.config.get(key)
        assert "MALLOC_TRIM_THRESHOLD_" not in env
        assert env["OMP_NUM_THREADS"] == 1 and env["OPENBLAS_NUM_THREADS"] == 1
    finally:
        dask.config.set({key: before})
