"""Prefect tasks around MLflow runs (addressed by run id, so any thread or worker can log)."""
from __future__ import annotations

from prefect import task

from bigrasp import tracking


@task(name="open-mlflow-run", retries=2, retry_delay_seconds=2)
def open_run(cfg: dict, config_yaml: str, experiment: str, run_name: str,
             tags: dict | None = None, parent_run_id: str | None = None) -> str:
    t = cfg.get("tracking", {})
    return tracking.start_run(experiment, run_name, cfg, config_yaml=config_yaml, tags=tags,
                              parent_run_id=parent_run_id, root=t.get("root"), uri=t.get("uri"))


@task(name="log-artifacts", retries=2, retry_delay_seconds=2)
def log_files(run_id: str, paths: list[str], artifact_path: str | None = None) -> None:
    for p in paths:
        tracking.log_artifact(run_id, p, artifact_path)


@task(name="log-metrics", retries=2, retry_delay_seconds=2)
def log_metrics(run_id: str, metrics: dict, step: int | None = None) -> None:
    tracking.log_metrics(run_id, metrics, step)


@task(name="close-mlflow-run")
def close_run(run_id: str, status: str = "FINISHED") -> None:
    tracking.end_run(run_id, status)
