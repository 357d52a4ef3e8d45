"""Prefect's view of the learning stage graph (``bigrasp.experiments.core``, the graph that
``ablate``, the studies and ``retrain`` run too): each stage a task of its own, its epochs, BSPN's
S ← B updates and the evaluation's progress in the run's log, and an error line for each object
whose prediction failed. The stages' files live in the graph's own cache (``stage_cache_dir``):
changing a late stage's config never retrains an early one, and a killed training resumes from
its checkpoint in the stage's folder."""
from __future__ import annotations

from pathlib import Path

from prefect import get_run_logger, task
from prefect.cache_policies import NO_CACHE

from bigrasp.experiments import core
from bigrasp.experiments.stage_cache import StageCache


def stage_cache_dir(cache_root: str | Path) -> str:
    """The stage graph's cache under a command's cache folder: the same for ``run`` and ``ablate``,
    so the ablation's ``full`` variant at the run's seed is the run's model, computed once."""
    return str(Path(cache_root) / "stages")


def _as_task(stage: str, compute):
    return task(name=stage, cache_policy=NO_CACHE, persist_result=False)(compute)()


def _epochs(stage: str, total: int):
    def log(epoch: int, metrics: dict) -> None:
        if epoch == 0 or (epoch + 1) % max(1, total // 10) == 0 or epoch + 1 == total:
            shown = ", ".join(f"{k}={v:.4f}" for k, v in metrics.items() if isinstance(v, float))
            get_run_logger().info("%s epoch %d/%d: %s", stage, epoch + 1, total, shown)
    return log


def _update(t: int, mean_b: float, balance: float) -> None:
    get_run_logger().info("bspn update S^%d = B^%d: mean labelled B %.3f, balance %.3f", t, t - 1, mean_b, balance)


def _progress(k: int, n: int, object_id: str) -> None:
    if k == n or k % max(1, n // 10) == 0:
        get_run_logger().info("evaluate %d/%d (%s)", k, n, object_id)


def _failed(object_id: str, message: str) -> None:
    get_run_logger().error("evaluate: %s failed, scored 0: %s", object_id, message)


HOOKS = core.StageHooks(run=_as_task, epochs=_epochs, updates=_update, progress=_progress, failed=_failed)


def train_models(cfg: dict, built: dict, cache_root: str) -> dict:
    """The model set of the dataset in ``built`` (its train split): ``{"model_dir", "model_key",
    "histories"}``."""
    train_ids = [s["id"] for s in built["specs"] if s["split"] == "train"]
    return core.train_models(cfg, built["root"], train_ids, StageCache(stage_cache_dir(cache_root)), HOOKS)


def evaluate(cfg: dict, built: dict, ids: list[str], models: dict, cache_root: str) -> dict:
    """``models`` (``train_models``'s, or ``{"model_dir"}`` of a set from elsewhere) on ``ids``:
    rows, prediction maps, the object and category tables and the summary metrics."""
    key = models.get("model_key") or core.model_dir_key(models["model_dir"])
    return core.evaluate_models(models["model_dir"], key, cfg, built["root"], ids,
                                StageCache(stage_cache_dir(cache_root)), HOOKS)
