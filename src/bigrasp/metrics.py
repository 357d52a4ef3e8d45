"""Evaluation metrics: BCACR (paper Sec. 4.2), contact precision/recall/IoU, per-category tables.

All rates are fractions in [0, 1]. A ratio whose denominator is zero (e.g. precision of an empty
prediction, BCACR of an object without annotations) is ``nan``, so that averages over objects
(``category_table``) skip it rather than count it as 0 or 1.
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from bigrasp.errors import InputError
from bigrasp.physics import balance_distance

RIGHT, LEFT = 1, 2


def _ratio(num: int, den: int) -> float:
    return float(num) / float(den) if den > 0 else float("nan")


def _as_labels(labels, n: int | None = None) -> np.ndarray:
    lab = np.asarray(labels).reshape(-1)
    if n is not None and lab.shape[0] != n:
        raise InputError("labels", f"expected {n} labels, got {lab.shape[0]}")
    if lab.size and not np.isin(lab, (0, RIGHT, LEFT)).all():
        raise InputError("labels", "labels must be in {0, 1 (right), 2 (left)}")
    return lab.astype(np.int64)


def bcacr(b, labels, tau_c: float = 0.7) -> float:
    """Bimanual contact annotation coverage rate, paper Sec. 4.2 (the paper's ×100% is dropped).

    C = number of annotated points (l_i ∈ {1, 2}); C_cover = number of points with b_i ≥ τ_c that
    are annotated; BCACR = C_cover / C. The denominator is the *annotated* count (as the paper
    writes it), so this is a coverage/recall measure: a map that is ≥ τ_c everywhere scores 1.
    ``nan`` if the object has no annotated point.
    """
    b = np.asarray(b, dtype=np.float64).reshape(-1)
    lab = _as_labels(labels, b.shape[0])
    annotated = lab > 0
    return _ratio(int((annotated & (b >= tau_c)).sum()), int(annotated.sum()))


def _index_mask(idx, n: int, name: str) -> np.ndarray:
    idx = np.asarray(idx, dtype=np.int64).reshape(-1)
    if idx.size and (idx.min() < 0 or idx.max() >= n):
        raise InputError(name, f"contact indices must lie in [0, {n})")
    mask = np.zeros(n, dtype=bool)
    mask[idx] = True
    return mask


def _prf(pred: np.ndarray, gt: np.ndarray) -> tuple[float, float, float]:
    tp = int((pred & gt).sum())
    return (_ratio(tp, int(pred.sum())), _ratio(tp, int(gt.sum())),
            _ratio(tp, int((pred | gt).sum())))


def contact_scores(pred_left_idx, pred_right_idx, labels, n: int) -> dict[str, float]:
    """Precision, recall and IoU of predicted contact points against the annotations, per hand
    (left vs l=2, right vs l=1) and combined (hand-aware: a left prediction on a right-labelled
    point is a miss; counts of both hands are pooled)."""
    lab = _as_labels(labels, n)
    pl = _index_mask(pred_left_idx, n, "pred_left_idx")
    pr = _index_mask(pred_right_idx, n, "pred_right_idx")
    gl, gr = lab == LEFT, lab == RIGHT
    out: dict[str, float] = {}
    for hand, pred, gt in (("left", pl, gl), ("right", pr, gr)):
        p, r, iou = _prf(pred, gt)
        out.update({f"{hand}_precision": p, f"{hand}_recall": r, f"{hand}_iou": iou})
    tp = int((pl & gl).sum() + (pr & gr).sum())
    n_pred, n_gt = int(pl.sum() + pr.sum()), int(gl.sum() + gr.sum())
    out["precision"] = _ratio(tp, n_pred)
    out["recall"] = _ratio(tp, n_gt)
    out["iou"] = _ratio(tp, n_pred + n_gt - tp)
    return out


def evaluate_object(b, labels, *, pred_left_idx=(), pred_right_idx=(), left_center=None,
                    right_center=None, object_id: str = "", category: str = "",
                    tau_c: float = 0.7, w_r: float = 0.12) -> dict[str, Any]:
    """One flat row of metrics for one object (normalised frame).

    Keys: ``id, category, n_points, bcacr`` and the :func:`contact_scores` keys; when both contact
    centres are given also ``balance_distance`` (Eq. 7 on the centres) and ``balance_ok``
    (1.0 if below ``w_r`` else 0.0, so its mean is the balance-ok rate).
    """
    b = np.asarray(b, dtype=np.float64).reshape(-1)
    n = b.shape[0]
    row: dict[str, Any] = {"id": object_id, "category": category, "n_points": n,
                           "bcacr": bcacr(b, labels, tau_c)}
    row.update(contact_scores(pred_left_idx, pred_right_idx, labels, n))
    if left_center is not None and right_center is not None:
        d = float(balance_distance(np.asarray(left_center, np.float64),
                                   np.asarray(right_center, np.float64)))
        row["balance_distance"] = d
        row["balance_ok"] = float(d < w_r)
    return row


def category_table(rows: Sequence[dict[str, Any]]) -> pd.DataFrame:
    """Per-category mean of every numeric column plus an ``overall`` row.

    ``overall`` is the mean over objects (each object weighs the same), not the mean of the
    category means. ``n_objects`` counts the rows; ``nan`` entries are skipped by the means.
    """
    if not rows:
        raise InputError("rows", "no metric rows to tabulate")
    df = pd.DataFrame(list(rows))
    if "category" not in df:
        raise InputError("rows", "metric rows need a 'category' key")
    numeric = df.drop(columns=["n_points"], errors="ignore").select_dtypes("number").columns
    table = df.groupby("category", sort=True)[list(numeric)].mean()
    table.insert(0, "n_objects", df.groupby("category", sort=True).size())
    overall = df[list(numeric)].mean().to_frame("overall").T
    overall.insert(0, "n_objects", len(df))
    table = pd.concat([table, overall])
    table.index.name = "category"
    return table
