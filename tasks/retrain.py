"""Prefect tasks of scheduled re-training: the data fingerprint, the registry look-ups, the
promotion decision and the alias move. Each is a thin wrapper over ``bigrasp.promotion`` or
``bigrasp.tracking``; registry state changes between runs, so none is cached."""
from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

from prefect import task
from prefect.cache_policies import NO_CACHE

from bigrasp import promotion, tracking
from bigrasp.configs import from_mapping

REGISTRY = dict(cache_policy=NO_CACHE, retries=2, retry_delay_seconds=2)


@task(name="data-fingerprint", cache_policy=NO_CACHE)
def fingerprint_task(folder: str) -> str:
    return promotion.data_fingerprint(folder)


@task(name="last-retrain-fingerprint", **REGISTRY)
def last_fingerprint_task(experiment: str, tracking_cfg: dict) -> dict | None:
    """``{"run_id", "fingerprint"}`` of the newest finished run of ``experiment`` that recorded a
    data fingerprint, or None."""
    tracking.configure(tracking_cfg.get("uri"), tracking_cfg.get("root"))
    return tracking.last_tagged_run(experiment, "data_fingerprint")


@task(name="champion-version", **REGISTRY)
def champion_task() -> str | None:
    return tracking.champion_version()


@task(name="champion-recorded-metrics", **REGISTRY)
def champion_metrics_task(version: str) -> dict:
    """The metrics logged by the run that produced the champion version."""
    return tracking.run_metrics(tracking.version_run_id(version))


@task(name="download-champion", **REGISTRY)
def download_champion_task(version: str, dest: str) -> str:
    Path(dest).mkdir(parents=True, exist_ok=True)
    return str(tracking.download_model_set(version, Path(dest)))


@task(name="promotion-decision", cache_policy=NO_CACHE)
def decide_task(candidate: dict, champion: dict | None, retrain: dict) -> dict:
    cfg = from_mapping(promotion.RetrainConfig, retrain, "retrain")
    return asdict(promotion.decide(candidate, champion, cfg.rule()))


@task(name="promote-champion", **REGISTRY)
def promote_task(version: str) -> None:
    tracking.set_alias(version)


@task(name="tag-run", **REGISTRY)
def tag_run(run_id: str, tags: dict) -> None:
    tracking.set_tags(run_id, tags)
