"""The single-hand comparison of the paper's Fig. 9: left- and right-hand SSPN trained separately
and stacked, against the joint (bimanual) prediction, on the same metrics.

- right-hand map: SSPN trained on the existing single-hand saliency S (the same stage, and cache
  entry, as the joint pipeline's SSPN);
- left-hand map: SSPN trained on a "left-hand single saliency" — the paper asks 30 users to mark
  where their left hand would grasp and takes each point's selection probability. Our stand-in is
  the simulated annotators' left-hand marks (``bimanual_labels(...).left_votes / n_users``, the same
  users and seed as the dataset's clean annotation);
- stacked map: ``s_r + s_l`` normalised to [0, 1] by its maximum (the paper: "combine … and
  normalise"). Predicted hand labels for the contact step: right where ``s_r >= tau`` and
  ``s_r > s_l``, left where ``s_l >= tau`` and ``s_l > s_r`` (tau = the BCPN threshold 0.5).
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from bigrasp.annotation.bimanual import BimanualConfig, bimanual_labels
from bigrasp.compute_device import on_device
from bigrasp.configs import from_mapping
from bigrasp.contacts import ContactConfig, extract_contacts
from bigrasp.datasets import load_dataset
from bigrasp.errors import InputError
from bigrasp.experiments import stages as S
from bigrasp.experiments.core import FAILED_ZERO, dataset_identity, training_env

EVAL_CODE = ("bigrasp.experiments.single_hand", "bigrasp.contacts", "bigrasp.metrics", "bigrasp.nets.sspn")
from bigrasp.experiments.stage_cache import StageCache, source_hash
from bigrasp.experiments.summary import summarise_rows
from bigrasp.metrics import evaluate_object
from bigrasp.model_set import load_weights
from bigrasp.nets.sspn import sspn_saliency_map
from bigrasp.records import ObjectRecord
from bigrasp.training.sspn_trainer import sspn_from_state


def left_hand_saliency(rec: ObjectRecord, seed: int, cfg: BimanualConfig) -> np.ndarray:
    """(N,) share of the simulated users whose left-hand mark covers each point (0 when unannotatable)."""
    if (np.asarray(rec.part_ids) < 0).all():
        return np.zeros(rec.n_points, np.float32)
    res = bimanual_labels(rec.points, rec.normals, rec.part_ids, rec.category, rec.center, cfg,
                          np.random.default_rng(int(seed) + 2), disturbed=False)  # the dataset's users
    return (res.left_votes / float(cfg.n_users)).astype(np.float32)


def stack_maps(s_right: np.ndarray, s_left: np.ndarray, tau: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """(stacked map in [0, 1], predicted labels in {0, 1 right, 2 left}); both (N,)."""
    total = np.asarray(s_right, np.float64) + np.asarray(s_left, np.float64)
    stacked = total / total.max() if total.max() > 0 else total
    labels = np.zeros(total.shape, np.int64)
    labels[(s_right >= tau) & (s_right > s_left)] = 1
    labels[(s_left >= tau) & (s_left > s_right)] = 2
    return stacked, labels


def _train_both(cfg: dict, root: str, train_ids: Sequence[str], cache: StageCache) -> tuple[str, str]:
    ds = load_dataset(root)
    recs = ds.records_by_id(list(train_ids))
    seeds = dict(zip(ds.manifest["id"], ds.manifest["seed"]))
    sspn_cfg, data, env = cfg["train"]["sspn"], dataset_identity(root, train_ids), training_env(cfg)
    dev = cfg.get("device", "cpu")
    bim = from_mapping(BimanualConfig, cfg["bimanual"], "bimanual")
    # the same key as the joint model's SSPN (experiments.core.train_models): shared, not retrained
    _, right = cache.run("sspn", [data, sspn_cfg, env], lambda w: S.sspn_stage(w, recs, sspn_cfg, device=dev))
    left_recs = lambda: [replace(r, saliency=left_hand_saliency(r, seeds[r.id], bim)) for r in recs]  # noqa: E731
    _, left = cache.run("sspn-left", [data, sspn_cfg, cfg["bimanual"], source_hash(("bigrasp.annotation",)), env],
                        lambda w: S.sspn_stage(w, left_recs(), sspn_cfg, device=dev))
    return right["model"], left["model"]


def _evaluate_one(rec: ObjectRecord, nets, tau_c: float, contacts: ContactConfig, maps_dir: Path) -> dict:
    p = rec.normalised_points
    s_r, s_l = (sspn_saliency_map(n, p, rec.normals) for n in nets)
    stacked, labels = stack_maps(s_r, s_l)
    try:
        c = extract_contacts(p, stacked, labels, contacts)
    except InputError as exc:
        return {"object_id": rec.id, "category": rec.category, "failed": 1.0, "error": str(exc),
                **{m: 0.0 for m in FAILED_ZERO}}
    row = evaluate_object(stacked, rec.labels, pred_left_idx=c.left_idx, pred_right_idx=c.right_idx,
                          left_center=c.left_center, right_center=c.right_center, object_id=rec.id,
                          category=rec.category, tau_c=tau_c)
    maps_dir.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(maps_dir / f"{rec.id}.npz", points=rec.points, labels_gt=rec.labels, s=s_r, b=s_l,
                        b_refined=stacked, labels=labels, left_idx=c.left_idx, right_idx=c.right_idx)
    return {**row, "failed": 0.0}


def stacked_single_hand(cfg: dict, root: str, train_ids: Sequence[str], test_ids: Sequence[str], cache_dir: str,
                        eval_root: str | None = None) -> dict:
    """The stacked baseline trained and evaluated; same return keys as ``train_and_evaluate``."""
    cache = StageCache(cache_dir)
    right, left = _train_both(cfg, root, train_ids, cache)
    inf, eroot = cfg["inference"], eval_root or root
    contacts = from_mapping(ContactConfig, inf.get("contacts", {}), "inference.contacts")

    def run(work: Path) -> dict:
        with on_device(cfg.get("device", "cpu")):
            nets = [sspn_from_state(load_weights(m)) for m in (right, left)]
            rows = [_evaluate_one(r, nets, float(inf.get("tau_c", 0.7)), contacts, work / "maps")
                    for r in load_dataset(eroot).records_by_id(list(test_ids))]
        pd.DataFrame(rows).to_csv(work / "objects.csv", index=False)
        return {"rows": rows, "maps_dir": str(work / "maps"), "objects_csv": str(work / "objects.csv")}

    _, ev = cache.run("evaluate-stacked", [right, left, dataset_identity(eroot, test_ids), inf, source_hash(EVAL_CODE)], run)
    summary, per_category, _ = summarise_rows(ev["rows"])
    return {"rows": ev["rows"], "summary": summary, "per_category": per_category, "model_dir": str(Path(right).parent),
            "histories": {}, "maps_dir": ev["maps_dir"], "objects_csv": ev["objects_csv"],
            "computed": list(cache.computed)}
