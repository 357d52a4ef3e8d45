"""Evaluating a model set on annotated objects: per-object rows of the paper's metrics.

Balance (Eq. 7, normalised frame; ok means below w_r) is reported for what the hands get and for
the pair the refinement looks at:
- ``balance_contacts`` (= ``balance_distance``) and ``balance_ok``: the centres of the two output
  contact sets — what ``bigrasp predict`` writes and the grasp optimiser aims at;
  ``test/balance_ok_rate`` is their rate;
- ``balance_pair`` and ``balance_pair_ok``: the refined pair's two points (the paper's pair,
  ``test/balance_pair_ok_rate``);
- ``balance_before`` / ``balance_after``: the refinement's own objective before and after it (the
  centres of the pair's hand-sized sets with ``contacts.method=patch``, the pair's points with
  ``kmeans``).
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from .compute_device import on_device
from .inference import Prediction, predict_object
from .metrics import bcacr, evaluate_object
from .model_set import ModelSet
from .records import ObjectRecord
from .refinement import hard_balance

import torch


def pair_balance(points: np.ndarray, b: np.ndarray, labels: np.ndarray) -> float:
    is_right = torch.as_tensor(labels == 1)
    if not is_right.any() or is_right.all():
        return float("nan")
    return float(hard_balance(torch.as_tensor(points), torch.as_tensor(b), is_right))


def evaluate_record(models: ModelSet, rec: ObjectRecord, *, tau_c: float = 0.7,
                    use_refinement: bool | None = None) -> tuple[dict, Prediction]:
    p = rec.normalised_points
    pred = predict_object(models, p, rec.normals, use_refinement=use_refinement, scale=rec.scale)
    c = pred.contacts
    w_r = models.config.refine.w_r
    row = evaluate_object(pred.b_refined, rec.labels, pred_left_idx=c.left_idx, pred_right_idx=c.right_idx,
                          left_center=c.left_center, right_center=c.right_center, object_id=rec.id,
                          category=rec.category, tau_c=tau_c, w_r=w_r)
    row["balance_contacts"] = row["balance_distance"]
    ref = pred.refine  # its pair may come from the unmasked labels (see inference.predict_object)
    before = ref.balance_before if ref is not None else pair_balance(p, pred.b, pred.labels)
    after = ref.balance_after if ref is not None else before
    pair = pred.pair_balance if np.isfinite(pred.pair_balance) else after
    row.update({
        "bcacr_before_refinement": bcacr(pred.b, rec.labels, tau_c),
        "balance_before": before, "balance_after": after,
        "balance_pair": pair, "balance_pair_ok": float(pair < w_r) if np.isfinite(pair) else 0.0,
        "refine_iterations": pred.refine.iterations if pred.refine is not None else 0,
        "refine_reached": float(pred.refine.reached) if pred.refine is not None else 0.0,
        "hand_sized": float(pred.hands is None or all(pred.hands.hand_sized().values())),
        "predict_s": float(sum(pred.timings.values())),
        "fallback": float(bool(pred.fallbacks)),
    })
    return row, pred


def evaluate_records(models: ModelSet, records: Sequence[ObjectRecord], *, tau_c: float = 0.7,
                     use_refinement: bool | None = None, maps_dir: Path | None = None,
                     progress: Callable[[int, int, str], None] | None = None,
                     device: str | None = "cpu") -> list[dict]:
    """Rows for every record; with ``maps_dir`` also ``<id>.npz`` holding S°, S, B, L̂, B_r, contacts.
    The networks run on ``device`` (``bigrasp.compute_device``)."""
    rows = []
    with on_device(device) as dev:
        models.to(dev)
        for k, rec in enumerate(records, 1):
            row, pred = evaluate_record(models, rec, tau_c=tau_c, use_refinement=use_refinement)
            rows.append(row)
            if maps_dir is not None:
                save_prediction(Path(maps_dir) / f"{rec.id}.npz", rec, pred)
            if progress:
                progress(k, len(records), rec.id)
    return rows


def save_prediction(path: Path, rec: ObjectRecord, pred: Prediction) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, points=rec.points, labels_gt=rec.labels, s0=pred.s0, s=pred.s, b=pred.b,
                        labels=pred.labels, b_refined=pred.b_refined, left_idx=pred.contacts.left_idx,
                        right_idx=pred.contacts.right_idx, center=rec.center, scale=rec.scale)
    return path
