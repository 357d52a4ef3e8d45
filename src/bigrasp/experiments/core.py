"""One configuration trained and evaluated end to end, each stage cached on disk.

Stage keys chain: a stage's key hashes its own config section, the dataset identity, the keys
of the stages it reads and, for training, the torch thread count (``numeric_env``), so two
variants that differ only at test time (baseline 7 and the full model) share every trained
network, and a re-run with the same inputs computes nothing.
"""
from __future__ import annotations

import hashlib
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from bigrasp.datasets import load_dataset
from bigrasp.evaluation import evaluate_records
from bigrasp.experiments import stages as S
from bigrasp.experiments.stage_cache import StageCache, numeric_env, source_hash
from bigrasp.experiments.summary import summarise_rows
from bigrasp.errors import InputError
from bigrasp.model_set import ModelSet

EVAL_CODE = ("bigrasp.evaluation", "bigrasp.inference", "bigrasp.refinement", "bigrasp.contacts", "bigrasp.metrics",
             "bigrasp.hand_contacts", "bigrasp.hand_patches", "bigrasp.nets.bcpn", "bigrasp.compute_device", "bigrasp.experiments.core")
FAILED_ZERO = ("bcacr", "precision", "recall", "iou")


def dataset_identity(root: str | Path, ids: Sequence[str]) -> list:
    manifest = Path(root) / "manifest.parquet"
    stamp = hashlib.sha256(manifest.read_bytes()).hexdigest()[:16] if manifest.is_file() else ""
    return [str(Path(root).resolve()), stamp, sorted(ids)]


def training_env(cfg: dict) -> dict:
    """What besides config, data and code sets trained weights: torch's thread count and the device
    (a GPU's reductions and random streams differ from the CPU's). Part of every training key."""
    return {**numeric_env(), "device": str(cfg.get("device", "cpu"))}


def train_models(cfg: dict, root: str, train_ids: Sequence[str], cache: StageCache) -> dict:
    """SSPN → CM → BSPN → BCPN → model set, cached per stage; returns paths, keys and histories."""
    tr, recs = cfg["train"], load_dataset(root).records_by_id(list(train_ids))
    dev = cfg.get("device", "cpu")
    data, env = dataset_identity(root, train_ids), training_env(cfg)
    k1, sspn = cache.run("sspn", [data, tr["sspn"], env], lambda w: S.sspn_stage(w, recs, tr["sspn"], device=dev))
    k2, s0 = cache.run("sspn-maps", [k1], lambda w: S.sspn_maps_stage(w, recs, sspn["model"], device=dev))
    k3, cm = cache.run("correction", [k2, tr["correction"], env],
                       lambda w: S.correction_stage(w, recs, tr["correction"], s0["maps"], device=dev))
    k4, s = cache.run("correction-maps", [k3],
                      lambda w: S.correction_maps_stage(w, recs, cm["model"], s0["maps"], device=dev))
    k5, bspn = cache.run("bspn", [k4, tr["bspn"], env],
                         lambda w: S.bspn_stage(w, recs, tr["bspn"], s["maps"], device=dev))
    k6, b = cache.run("bspn-maps", [k5, tr["bspn"]],
                      lambda w: S.bspn_maps_stage(w, recs, bspn["model"], tr["bspn"], s["maps"], device=dev))
    k7, bcpn = cache.run("bcpn", [k6, tr["bcpn"], tr["bspn"], env],
                         lambda w: S.bcpn_stage(w, recs, tr["bcpn"], tr["bspn"], b["maps"], s["maps"], device=dev))
    k8, ms = cache.run("model-set", [k1, k3, k5, k7, tr, cfg["inference"]],
                       lambda w: {"model_dir": str(S.build_model_set(sspn["model"], cm["model"], bspn["model"],
                                                                     bcpn["model"], tr, cfg["inference"])
                                                   .save(w / "model"))})
    histories = {"sspn": sspn["history"], "correction": cm["history"], "bspn": bspn["history"],
                 "bcpn": bcpn["history"]}
    return {"model_dir": ms["model_dir"], "model_key": k8, "histories": histories}


def evaluate_models(model_dir: str, model_key: str, cfg: dict, root: str, test_ids: Sequence[str],
                    cache: StageCache) -> dict:
    """Evaluation on ``test_ids`` (cached): rows, ``<id>.npz`` prediction maps, CSV tables."""
    inf = cfg["inference"]
    tau, refine = float(inf.get("tau_c", 0.7)), bool(inf.get("use_refinement", True))

    def run(work: Path) -> dict:
        recs = load_dataset(root).records_by_id(list(test_ids))
        rows = evaluate_each(ModelSet.load(model_dir), recs, tau, refine, work / "maps", cfg.get("device", "cpu"))
        pd.DataFrame(rows).to_csv(work / "objects.csv", index=False)
        return {"rows": rows, "maps_dir": str(work / "maps"), "objects_csv": str(work / "objects.csv")}

    _, out = cache.run("evaluate", [model_key, source_hash(EVAL_CODE), dataset_identity(root, test_ids), tau, refine,
                                    str(cfg.get("device", "cpu"))], run)
    return out


def evaluate_each(models: ModelSet, recs, tau: float, refine: bool, maps_dir: Path,
                  device: str | None = "cpu") -> list[dict]:
    """``evaluate_records`` object by object; an object whose prediction cannot give contacts for
    both hands (an InputError, e.g. a weak model labelling no point for one hand) becomes a row
    with ``failed=1`` and BCACR/precision/recall/IoU 0 (a failed prediction covers nothing)."""
    rows = []
    for rec in recs:
        try:
            row = evaluate_records(models, [rec], tau_c=tau, use_refinement=refine, maps_dir=maps_dir,
                                   device=device)[0]
            rows.append({**row, "failed": 0.0})
        except InputError as exc:
            rows.append({"object_id": rec.id, "category": rec.category, "failed": 1.0, "error": str(exc),
                         **{m: 0.0 for m in FAILED_ZERO}})
    return rows


def train_and_evaluate(cfg: dict, root: str, train_ids: Sequence[str], test_ids: Sequence[str],
                       cache_dir: str, eval_root: str | None = None) -> dict:
    """Train every network of ``cfg`` on ``train_ids`` of the dataset at ``root`` and evaluate on
    ``test_ids`` (of ``eval_root``, default ``root``: e.g. clean test labels for a model trained on
    disturbed annotations). Returns rows, summary metrics, paths and which stages were computed."""
    cache = StageCache(cache_dir)
    models = train_models(cfg, root, train_ids, cache)
    ev = evaluate_models(models["model_dir"], models["model_key"], cfg, eval_root or root, test_ids, cache)
    summary, per_category, _ = summarise_rows(ev["rows"])
    return {"rows": ev["rows"], "summary": summary, "per_category": per_category, "model_dir": models["model_dir"],
            "histories": models["histories"], "maps_dir": ev["maps_dir"], "objects_csv": ev["objects_csv"],
            "computed": list(cache.computed)}
