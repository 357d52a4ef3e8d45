"""The stage graph of the learning half, run by every command that trains or evaluates (``run``,
``retrain``, ``ablate``, the studies): SSPN → CM → BSPN → BCPN → model set → evaluation, each
stage cached on disk. No orchestrator inside, so a Dask worker runs it as it is; an orchestrator
adds logging and its own view of each stage through ``StageHooks``.

Stage keys chain: a stage's key hashes its own config section, the dataset identity, the keys
of the stages it reads and, for training, the torch thread count (``numeric_env``), so two
variants that differ only at test time (baseline 7 and the full model) share every trained
network, ``bigrasp ablate``'s ``full`` variant at the run's seed is ``bigrasp run``'s model, and a
re-run with the same inputs computes nothing.

One rule for an object whose prediction fails (an ``InputError``, e.g. a weak model labelling no
point for one hand): it becomes a row with ``failed=1`` and BCACR/precision/recall/IoU 0 (a failed
prediction covers nothing), ``StageHooks.failed`` reports it by name, the other objects complete,
and the summary counts it (``test/failed``, the share of failed objects).
"""
from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from bigrasp.datasets import load_dataset
from bigrasp.datasets.store import records_fingerprint
from bigrasp.evaluation import evaluate_records
from bigrasp.experiments import stages as S
from bigrasp.experiments.stage_cache import StageCache, numeric_env, source_hash
from bigrasp.experiments.summary import summarise_rows
from bigrasp.errors import InputError
from bigrasp.model_set import ModelSet

EVAL_CODE = ("bigrasp.evaluation", "bigrasp.inference", "bigrasp.refinement", "bigrasp.contacts", "bigrasp.metrics",
             "bigrasp.hand_contacts", "bigrasp.hand_patches", "bigrasp.nets.bcpn", "bigrasp.compute_device",
             "bigrasp.experiments.summary", "bigrasp.experiments.core")
FAILED_ZERO = ("bcacr", "precision", "recall", "iou")
LEARNING_STAGES = ("sspn", "sspn-maps", "correction", "correction-maps", "bspn", "bspn-maps", "bcpn", "model-set")

EpochLog = Callable[[int, dict], None]


def _run_plainly(stage: str, compute: Callable[[], tuple[str, dict]]) -> tuple[str, dict]:
    return compute()


@dataclass
class StageHooks:
    """What an orchestrator adds around the graph; the defaults add nothing.

    ``run(stage, compute)`` runs one stage (``compute()`` returns the cache's ``(key, result)``):
    a Prefect flow makes each stage a task of its own. ``epochs(stage, total)`` gives a per-epoch
    callback for a training stage (or None), ``updates`` BSPN's S ← B update callback,
    ``progress(k, n, object_id)`` follows the evaluation, ``failed(object_id, message)`` hears of
    each object whose prediction failed (also when the evaluation comes from the cache)."""

    run: Callable[[str, Callable[[], tuple[str, dict]]], tuple[str, dict]] = _run_plainly
    epochs: Callable[[str, int], EpochLog | None] | None = None
    updates: Callable | None = None
    progress: Callable[[int, int, str], None] | None = None
    failed: Callable[[str, str], None] | None = None

    def epoch_log(self, stage: str, cfg: dict) -> EpochLog | None:
        return self.epochs(stage, int(cfg.get("epochs", 0))) if self.epochs else None


def dataset_identity(root: str | Path, ids: Sequence[str]) -> list:
    """What a stage reading the records ``ids`` keys on: the dataset's folder, the ids and their
    records' content, not the whole manifest, so objects added to the validation split retrain
    nothing and re-evaluate only the split they join."""
    return [str(Path(root).resolve()), records_fingerprint(root, ids), sorted(ids)]


def training_env(cfg: dict) -> dict:
    """What besides config, data and code sets trained weights: torch's thread count and the device
    (a GPU's reductions and random streams differ from the CPU's). Part of every training key."""
    return {**numeric_env(), "device": str(cfg.get("device", "cpu"))}


def model_dir_key(model_dir: str | Path) -> str:
    """A key for a model set that the graph did not train (a champion downloaded from the
    registry): the hash of its files, so the same weights are evaluated once."""
    h = hashlib.sha256()
    for f in sorted(p for p in Path(model_dir).rglob("*") if p.is_file()):
        h.update(f.relative_to(model_dir).as_posix().encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def train_models(cfg: dict, root: str, train_ids: Sequence[str], cache: StageCache,
                 hooks: StageHooks | None = None) -> dict:
    """SSPN → CM → BSPN → BCPN → model set, cached per stage; returns paths, keys and histories."""
    hooks = hooks or StageHooks()
    tr, recs = cfg["train"], load_dataset(root).records_by_id(list(train_ids))
    dev = cfg.get("device", "cpu")
    data, env = dataset_identity(root, train_ids), training_env(cfg)

    def stage(name: str, parts: list, fn: Callable[[Path], dict]) -> tuple[str, dict]:
        return hooks.run(name, lambda: cache.run(name, parts, fn))

    k1, sspn = stage("sspn", [data, tr["sspn"], env],
                     lambda w: S.sspn_stage(w, recs, tr["sspn"], on_epoch=hooks.epoch_log("sspn", tr["sspn"]),
                                            device=dev))
    k2, s0 = stage("sspn-maps", [k1], lambda w: S.sspn_maps_stage(w, recs, sspn["model"], device=dev))
    k3, cm = stage("correction", [k2, tr["correction"], env],
                   lambda w: S.correction_stage(w, recs, tr["correction"], s0["maps"],
                                                on_epoch=hooks.epoch_log("correction", tr["correction"]), device=dev))
    k4, s = stage("correction-maps", [k3],
                  lambda w: S.correction_maps_stage(w, recs, cm["model"], s0["maps"], device=dev))
    k5, bspn = stage("bspn", [k4, tr["bspn"], env],
                     lambda w: S.bspn_stage(w, recs, tr["bspn"], s["maps"], on_epoch=hooks.epoch_log("bspn", tr["bspn"]),
                                            on_update=hooks.updates, device=dev))
    k6, b = stage("bspn-maps", [k5, tr["bspn"]],
                  lambda w: S.bspn_maps_stage(w, recs, bspn["model"], tr["bspn"], s["maps"], device=dev))
    k7, bcpn = stage("bcpn", [k6, tr["bcpn"], tr["bspn"], env],
                     lambda w: S.bcpn_stage(w, recs, tr["bcpn"], tr["bspn"], b["maps"], s["maps"],
                                            on_epoch=hooks.epoch_log("bcpn", tr["bcpn"]), device=dev))
    k8, ms = stage("model-set", [k1, k3, k5, k7, tr, cfg["inference"]],
                   lambda w: {"model_dir": str(S.build_model_set(sspn["model"], cm["model"], bspn["model"],
                                                                 bcpn["model"], tr, cfg["inference"])
                                               .save(w / "model"))})
    histories = {"sspn": sspn["history"], "correction": cm["history"], "bspn": bspn["history"],
                 "bcpn": bcpn["history"]}
    return {"model_dir": ms["model_dir"], "model_key": k8, "histories": histories}


def evaluate_models(model_dir: str, model_key: str, cfg: dict, root: str, test_ids: Sequence[str],
                    cache: StageCache, hooks: StageHooks | None = None) -> dict:
    """Evaluation on ``test_ids`` (cached): rows, ``<id>.npz`` prediction maps, the per-object and
    per-category CSV tables, and the summary metrics (``summarise_rows``)."""
    hooks = hooks or StageHooks()
    inf, dev = cfg["inference"], str(cfg.get("device", "cpu"))
    tau, refine = float(inf.get("tau_c", 0.7)), bool(inf.get("use_refinement", True))

    def run(work: Path) -> dict:
        recs = load_dataset(root).records_by_id(list(test_ids))
        rows = evaluate_each(ModelSet.load(model_dir), recs, tau, refine, work / "maps", dev, hooks)
        pd.DataFrame(rows).to_csv(work / "objects.csv", index=False)
        summarise_rows(rows)[2].to_csv(work / "categories.csv")
        return {"rows": rows, "maps_dir": str(work / "maps"), "objects_csv": str(work / "objects.csv"),
                "categories_csv": str(work / "categories.csv")}

    parts = [model_key, source_hash(EVAL_CODE), dataset_identity(root, test_ids), tau, refine, dev]
    _, out = hooks.run("evaluate", lambda: cache.run("evaluate", parts, run))
    if hooks.failed:                       # every time, from the cache too: a failure is never silent
        for row in out["rows"]:
            if row.get("failed"):
                hooks.failed(row["object_id"], row.get("error", ""))
    summary, per_category, _ = summarise_rows(out["rows"])
    return {**out, "summary": summary, "per_category": per_category}


def evaluate_each(models: ModelSet, recs, tau: float, refine: bool, maps_dir: Path,
                  device: str | None = "cpu", hooks: StageHooks | None = None) -> list[dict]:
    """``evaluate_records`` object by object, a failed prediction becoming a failed row (module doc)."""
    hooks = hooks or StageHooks()
    rows = []
    for k, rec in enumerate(recs, 1):
        try:
            row = evaluate_records(models, [rec], tau_c=tau, use_refinement=refine, maps_dir=maps_dir,
                                   device=device)[0]
            rows.append({**row, "failed": 0.0})
        except InputError as exc:
            rows.append({"object_id": rec.id, "category": rec.category, "failed": 1.0, "error": str(exc),
                         **{m: 0.0 for m in FAILED_ZERO}})
        if hooks.progress:
            hooks.progress(k, len(recs), rec.id)
    return rows


def train_and_evaluate(cfg: dict, root: str, train_ids: Sequence[str], test_ids: Sequence[str],
                       cache_dir: str, eval_root: str | None = None, hooks: StageHooks | None = None) -> dict:
    """Train every network of ``cfg`` on ``train_ids`` of the dataset at ``root`` and evaluate on
    ``test_ids`` (of ``eval_root``, default ``root``: e.g. clean test labels for a model trained on
    disturbed annotations). Returns rows, summary metrics, paths and which stages were computed."""
    cache = StageCache(cache_dir)
    models = train_models(cfg, root, train_ids, cache, hooks)
    ev = evaluate_models(models["model_dir"], models["model_key"], cfg, eval_root or root, test_ids, cache, hooks)
    return {"rows": ev["rows"], "summary": ev["summary"], "per_category": ev["per_category"],
            "model_dir": models["model_dir"], "histories": models["histories"], "maps_dir": ev["maps_dir"],
            "objects_csv": ev["objects_csv"], "categories_csv": ev["categories_csv"],
            "computed": list(cache.computed)}
