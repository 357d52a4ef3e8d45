"""The Dask task runner spawns its local workers without distributed's malloc-trim threshold."""
import dask
import distributed  # noqa: F401

from flows.runners import task_runner

KEY = "distributed.nanny.pre-spawn-environ"
DISTRIBUTED_DEFAULT = {"MALLOC_TRIM_THRESHOLD_": 65536, "OMP_NUM_THREADS": 1, "MKL_NUM_THREADS": 1,
                       "OPENBLAS_NUM_THREADS": 1}


def test_local_dask_runner_drops_malloc_trim_but_keeps_thread_limits():
    with dask.config.set({KEY: dict(DISTRIBUTED_DEFAULT)}):   # restored on exit, whatever the runner set
        task_runner({"kind": "dask", "workers": 2})
        env = dask.config.get(KEY)
        assert "MALLOC_TRIM_THRESHOLD_" not in env
        assert env["OMP_NUM_THREADS"] == 1 and env["OPENBLAS_NUM_THREADS"] == 1


def test_an_existing_cluster_keeps_its_own_environment():
    with dask.config.set({KEY: dict(DISTRIBUTED_DEFAULT)}):
        task_runner({"kind": "dask", "address": "tcp://127.0.0.1:8786"})
        assert dask.config.get(KEY)["MALLOC_TRIM_THRESHOLD_"] == 65536
