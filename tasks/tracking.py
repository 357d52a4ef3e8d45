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


@task(name="log-training-history", retries=2, retry_delay_seconds=2)
def log_history(run_id: str, histories: dict) -> None:
    """Per-epoch losses and every BSPN iteration update with its two stop measures, as steps."""
    import json

    for stage, path in histories.items():
        hist = json.loads(open(path).read())
        epochs = hist["epochs"] if isinstance(hist, dict) else hist
        for epoch, metrics in enumerate(epochs or []):
            tracking.log_metrics(run_id, {f"train/{stage}/{k}": v for k, v in metrics.items()
                                          if isinstance(v, (int, float))}, step=epoch)
        if isinstance(hist, dict):
            for u in hist.get("updates") or []:
                tracking.log_metrics(run_id, {"train/bspn/iteration_mean_labelled_b": u["mean_b"],
                                              "train/bspn/iteration_balance": u["balance"],
                                              "train/bspn/iteration_epoch": u["epoch"]}, step=int(u["t"]))


@task(name="register-model-set", retries=2, retry_delay_seconds=2)
def register_models(run_id: str, artifact_path: str = "model", alias: str | None = "champion") -> str:
    return tracking.register_model_set(run_id, artifact_path, alias=alias)
