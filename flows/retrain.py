"""Scheduled re-training with model promotion, as one Prefect flow and one MLflow run in the
``retrain.experiment`` experiment (default ``bigrasp-retrain``).

1. Fingerprint the data (a user's mesh folder with ``data=meshes``; else the dataset folder after
   ``prepare``). Unchanged since the last finished retrain run and not ``retrain.force``: record a
   ``skipped`` run and stop.
2. Train a candidate with the pipeline's wiring, in a cache folder per fingerprint (new data always
   trains afresh; a forced rerun on the same data is served from the cache), and score it on the
   dataset's fixed test split.
3. Register it as a new version of ``bigrasp`` without an alias; score the champion on the same
   test split (or read its run's metrics); apply ``bigrasp.promotion.decide``; move ``champion``
   only when promoting. The run's tags ``decision``, ``reason``, ``candidate_version``,
   ``champion_version_before``/``after`` and metrics ``test/*`` (candidate), ``champion/test/*``
   record the decision either way.
"""
from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

from prefect import flow

from bigrasp.configs import from_mapping
from bigrasp.errors import InputError
from bigrasp.paths import resolve_under_home
from bigrasp.promotion import RetrainConfig
from bigrasp.tasks import learning as L, retrain as R
from bigrasp.tasks.tracking import close_run, log_files, log_history, log_metrics, open_run, register_models

from .prepare import build_dataset


@flow(name="bigrasp-retrain")
def retrain_flow(cfg: dict, config_yaml: str = "") -> dict:
    rt = asdict(from_mapping(RetrainConfig, cfg.get("retrain"), "retrain"))
    last = R.last_fingerprint_task(rt["experiment"], cfg.get("tracking", {}))
    built = None
    if cfg["data"]["source"] == "meshes":
        folder = str(Path(cfg["data"]["path"]).expanduser())
    else:
        built = build_dataset(cfg)
        folder = built["root"]
    fp = R.fingerprint_task(folder)
    run_id = open_run(cfg, config_yaml, rt["experiment"], "retrain",
                      tags={"flow": "retrain", "dataset": cfg["data"]["name"], "data_fingerprint": fp})
    status = "FAILED"
    try:
        if last and last["fingerprint"] == fp and not rt["force"]:
            result = {**_skip(run_id, fp, last["run_id"]), "errors": (built or {}).get("errors", [])}
        else:
            result = _train_and_decide(cfg, rt, built or build_dataset(cfg), run_id, fp)
        status = "FINISHED"
        return result
    finally:
        close_run(run_id, status)


def _skip(run_id: str, fp: str, last_run: str) -> dict:
    champion = R.champion_task()
    tags = {"decision": "skipped", "reason": f"data unchanged since run {last_run}",
            "champion_version_before": champion or "none", "champion_version_after": champion or "none"}
    R.tag_run(run_id, tags)
    return {"run_id": run_id, "fingerprint": fp, **tags, "summary": [f"retrain: skipped ({tags['reason']})"]}


def _split_ids(built: dict) -> tuple[list[str], list[str]]:
    train = [s["id"] for s in built["specs"] if s["split"] == "train"]
    test = [s["id"] for s in built["specs"] if s["split"] == "test"]
    if not train or not test:
        raise InputError(built["root"], f"retraining needs train and test objects "
                                        f"(has {len(train)} train, {len(test)} test)")
    return train, test


def _score(cache: str, built: dict, test_ids: list[str], models: dict, cfg: dict) -> dict:
    """Summary metrics of a model set on the fixed test split (an object it cannot predict scores 0
    and is counted in ``test/failed``)."""
    return L.evaluate(cfg, built, test_ids, models, cache)["summary"]


def _champion_metrics(cfg: dict, rt: dict, built: dict, test_ids: list[str], version: str,
                      cache: Path) -> tuple[dict, str]:
    """The champion's metrics on the candidate's test split; with ``retrain.reevaluate_champion``
    off, those its own run recorded (possibly on another split: the tag says so). A champion that
    cannot be scored on the same split is an error, not a silent switch to the recorded metrics."""
    if not rt["reevaluate_champion"]:
        return R.champion_metrics_task(version), "recorded by its run (retrain.reevaluate_champion=false)"
    why = "its evaluation returned no metrics"
    try:
        local = R.download_champion_task(version, str(cache / f"champion-v{version}"))
        scored = _score(str(cache), built, test_ids, {"model_dir": local}, cfg)
    except (LookupError, InputError, OSError) as exc:
        scored, why = None, str(exc)
    if not scored:
        raise InputError(f"champion version {version}",
                         f"cannot be scored on the candidate's test split ({why}); nothing was promoted. "
                         "retrain.reevaluate_champion=false compares with the metrics its run recorded")
    return scored, "re-evaluated on the same test split"


def _train_and_decide(cfg: dict, rt: dict, built: dict, run_id: str, fp: str) -> dict:
    _, test_ids = _split_ids(built)
    cache = resolve_under_home(cfg["out_dir"]) / "cache" / f"retrain-{fp}"
    models = L.train_models(cfg, built, str(cache))
    log_history(run_id, models["histories"])
    log_files(run_id, [models["model_dir"]], "model")
    candidate = _score(str(cache), built, test_ids, models, cfg)
    version = register_models(run_id, "model", alias=None)
    before = R.champion_task()
    champion, source = (_champion_metrics(cfg, rt, built, test_ids, before, cache) if before
                        else (None, "none"))
    d = R.decide_task(candidate, champion, rt)
    if d["promote"]:
        R.promote_task(version)
    tags = {"decision": "promote" if d["promote"] else "keep", "reason": d["reason"],
            "candidate_version": version, "champion_version_before": before or "none",
            "champion_version_after": version if d["promote"] else before, "champion_metrics": source}
    R.tag_run(run_id, tags)
    log_metrics(run_id, {**candidate, **{f"champion/{k}": v for k, v in (champion or {}).items()
                                         if k.startswith("test/")}, "retrain/promoted": float(d["promote"])})
    summary = [f"retrain: {tags['decision']} ({d['reason']})", f"candidate: bigrasp version {version}",
               f"champion: version {tags['champion_version_after']}"]
    return {"run_id": run_id, "fingerprint": fp, **tags, "candidate_metrics": candidate,
            "champion_metrics": champion, "summary": summary, "errors": built.get("errors", [])}
