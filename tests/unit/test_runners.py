"""The Dask task runner spawns its local workers without distributed's malloc-trim threshold."""
import dask
import distributed  # noqa: F401

from bigrasp.flows.runners import task_runner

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


def test_local_dask_workers_get_the_flows_prefect_api_and_the_environment_is_restored(monkeypatch):
    from prefect.settings import PREFECT_API_URL, temporary_settings

    from bigrasp.flows.runners import worker_api

    monkeypatch.setenv("PREFECT_API_URL", "http://before:1/api")
    with temporary_settings(updates={PREFECT_API_URL: "http://127.0.0.1:4200/api"}):
        with worker_api({"kind": "dask", "workers": 2}) as url:
            assert url == "http://127.0.0.1:4200/api"
            import os
            assert os.environ["PREFECT_API_URL"] == url      # what the spawned workers inherit
        assert os.environ["PREFECT_API_URL"] == "http://before:1/api"


def test_serial_runs_and_existing_clusters_leave_the_prefect_api_alone(monkeypatch):
    import os

    from bigrasp.flows.runners import worker_api

    monkeypatch.delenv("PREFECT_API_URL", raising=False)
    for runner in ({"kind": "serial"}, {"kind": "dask", "address": "tcp://127.0.0.1:8786"}):
        with worker_api(runner) as url:
            assert url is None and "PREFECT_API_URL" not in os.environ
