"""The Prefect task of the ablation and the studies: one configuration (variant × seed) trained,
evaluated and logged as a child MLflow run. The work itself is ``bigrasp.experiments`` (no Prefect
inside), so the task runs equally in a thread or on a Dask worker process; every worker logs to
the same MLflow store (``tracking.uri`` / ``MLFLOW_TRACKING_URI``)."""
from __future__ import annotations

import os
import time

from prefect import get_run_logger, task
from prefect.cache_policies import NO_CACHE

from bigrasp import tracking
from bigrasp.experiments import train_and_evaluate


def _retry(fn, tries: int = 6, delay: float = 1.0):
    """MLflow calls against a shared sqlite file can meet a lock held by another worker."""
    for k in range(tries):
        try:
            return fn()
        except Exception:  # noqa: BLE001 (mlflow/sqlalchemy raise several types for a locked db)
            if k == tries - 1:
                raise
            time.sleep(delay * (k + 1))


def log_child_run(cfg: dict, name: str, tags: dict, parent_run_id: str, experiment: str, result: dict) -> str:
    t = cfg.get("tracking", {})
    run_id = _retry(lambda: tracking.start_run(experiment, name, cfg, tags=tags, parent_run_id=parent_run_id,
                                               root=t.get("root"), uri=t.get("uri")))
    _retry(lambda: tracking.log_metrics(run_id, {**result["summary"], **result["per_category"]}))
    _retry(lambda: tracking.log_artifact(run_id, result["objects_csv"], "report"))
    _retry(lambda: tracking.end_run(run_id, "FINISHED"))
    return run_id


@task(name="ablation-variant", cache_policy=NO_CACHE, persist_result=False)
def variant_task(cfg: dict, name: str, seed: int, root: str, train_ids: list[str], test_ids: list[str],
                 cache_dir: str, parent_run_id: str, experiment: str, tags: dict | None = None,
                 eval_root: str | None = None, method: str = "joint", threads: int | None = None) -> dict:
    """Train + evaluate ``cfg`` (already the variant's resolved config) and log a child run tagged
    with ``tags`` (``variant``/``seed`` for the ablation). ``method="stacked_single_hand"`` runs the
    single-hand comparison of the paper's Fig. 9 instead of the joint model."""
    import torch

    before = torch.get_num_threads()
    if threads:
        torch.set_num_threads(int(threads))
    try:
        return _variant(cfg, name, seed, root, train_ids, test_ids, cache_dir, parent_run_id, experiment, tags,
                        eval_root, method)
    finally:
        torch.set_num_threads(before)     # a serial run's process keeps its own thread count


def _variant(cfg: dict, name: str, seed: int, root: str, train_ids: list[str], test_ids: list[str],
             cache_dir: str, parent_run_id: str, experiment: str, tags: dict | None, eval_root: str | None,
             method: str) -> dict:
    logger = get_run_logger()
    start = time.perf_counter()
    if method == "stacked_single_hand":
        from bigrasp.experiments.single_hand import stacked_single_hand

        result = stacked_single_hand(cfg, root, train_ids, test_ids, cache_dir, eval_root=eval_root)
    else:
        result = train_and_evaluate(cfg, root, train_ids, test_ids, cache_dir, eval_root=eval_root)
    run_id = log_child_run(cfg, f"{name}-seed{seed}", {"seed": str(seed), **(tags or {})}, parent_run_id,
                           experiment, result)
    logger.info("%s seed %d: bcacr %.3f (computed %s) in %.1f s", name, seed, result["summary"].get("test/bcacr", -1),
                ",".join(result["computed"]) or "nothing", time.perf_counter() - start)
    return {"name": name, "variant": name, "seed": int(seed), "run_id": run_id, "summary": result["summary"],
            "per_category": result["per_category"], "maps_dir": result["maps_dir"],
            "model_dir": result["model_dir"], "computed": result["computed"], "pid": os.getpid()}
