"""Grasp coverage, the statistic of the paper's Fig. 1 user study.

Fig. 1: "The grasp coverage is defined as the percentage of users who labeled single-handed
grasping positions are covered by bimanual grasping positions" (above 70 % for most categories).
Per object (interpretation): the single-handed grasp positions G are the points with
s_i >= threshold (default 0.7, the tau_c of the paper's BCACR metric), or the ``top_k`` points by
saliency when ``top_k`` is given; the bimanual positions are the points with l_i in {1, 2},
optionally dilated by ``radius`` (every point within ``radius`` of a labelled point counts as
covered). coverage = |G intersect bimanual| / |G|; NaN when G is empty.
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping

import numpy as np
import pandas as pd
from scipy.spatial import cKDTree

from bigrasp.annotation.inputs import check_points
from bigrasp.errors import InputError


def grasp_positions(saliency: np.ndarray, threshold: float = 0.7, top_k: int | None = None) -> np.ndarray:
    """Mask of the single-handed grasp positions G (module docstring). (N,) bool"""
    s = np.asarray(saliency, dtype=np.float64)
    if top_k is None:
        return s >= threshold
    if top_k < 1:
        raise InputError("top_k", f"must be >= 1, got {top_k}")
    mask = np.zeros(s.shape, dtype=bool)
    mask[np.argsort(-s, kind="stable")[: min(top_k, len(s))]] = True
    return mask


def bimanual_positions(points: np.ndarray, labels: np.ndarray, radius: float = 0.0) -> np.ndarray:
    """Mask of points with l_i in {1, 2}, dilated by ``radius`` (metres, same units as points)."""
    labelled = np.asarray(labels) > 0
    if radius <= 0.0 or not labelled.any() or labelled.all():
        return labelled
    dist, _ = cKDTree(points[labelled]).query(points, k=1, distance_upper_bound=radius)
    return np.isfinite(dist)


def grasp_coverage(points, saliency, labels, threshold: float = 0.7, top_k: int | None = None,
                   radius: float = 0.0) -> float:
    """Share of single-handed grasp positions covered by bimanual positions (Fig. 1)."""
    pts = check_points(points)
    s, lab = np.asarray(saliency), np.asarray(labels)
    if s.shape != (len(pts),) or lab.shape != (len(pts),):
        raise InputError("saliency/labels", f"expected shape ({len(pts)},), got {s.shape} and {lab.shape}")
    grasp = grasp_positions(s, threshold, top_k)
    if not grasp.any():
        return float("nan")
    covered = bimanual_positions(pts, lab, radius)
    return float(np.mean(covered[grasp]))


def _record_coverage(rec, **kwargs) -> tuple[str, float]:
    if isinstance(rec, Mapping):
        if "coverage" in rec:
            return str(rec["category"]), float(rec["coverage"])
        return str(rec["category"]), grasp_coverage(rec["points"], rec["saliency"], rec["labels"], **kwargs)
    return str(rec.category), grasp_coverage(rec.points, rec.saliency, rec.labels, **kwargs)


def coverage_table(records: Iterable, **kwargs) -> pd.DataFrame:
    """Per-category mean, std (ddof=1) and n of the grasp coverage, NaN objects skipped.

    A record is an ObjectRecord-like object (category, points, saliency, labels) or a mapping
    with "category" and either "coverage" or those arrays; ``kwargs`` go to ``grasp_coverage``.
    """
    rows = [_record_coverage(r, **kwargs) for r in records]
    frame = pd.DataFrame(rows, columns=["category", "coverage"]).dropna()
    table = frame.groupby("category")["coverage"].agg(["mean", "std", "count"])
    return table.rename(columns={"count": "n"}).astype({"n": int})
