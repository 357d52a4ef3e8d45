"""Scores of a simulated grasp: agreement with the human bimanual annotation and Q1 over its
contacts (paper Sec. 4.4 / Fig. 9 comparison).

Agreement (interpretation): the share of a hand's contact points whose nearest sampled object point carries
that hand's human label (right hand on label 1, left on label 2). The single-handed baseline has
no side convention in the annotation, so its one hand agrees on either label (1 or 2). Over two
hands the shares are pooled over all contact points.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.spatial import cKDTree

from bigrasp.errors import InputError
from bigrasp.grasp.quality import Q1Config, q1_with_config

HAND_LABELS: dict[str, tuple[int, ...]] = {"right": (1,), "left": (2,)}
SINGLE_HAND_LABELS: tuple[int, ...] = (1, 2)


def labels_at(contacts, points, labels) -> np.ndarray:
    """(k,) label of the nearest of ``points`` (N, 3) to each contact (k, 3)."""
    c = np.asarray(contacts, float).reshape(-1, 3)
    p, lab = np.asarray(points, float), np.asarray(labels).reshape(-1)
    if p.ndim != 2 or p.shape[1] != 3 or len(lab) != len(p) or len(p) == 0:
        raise InputError("labels", f"expected (N, 3) points and (N,) labels, got {p.shape}, {lab.shape}")
    if len(c) == 0:
        return np.zeros(0, dtype=lab.dtype)
    return lab[cKDTree(p).query(c)[1]]


def annotation_agreement(contacts: dict[str, np.ndarray], points, labels, single: bool = False) -> float:
    """Pooled share in [0, 1] of the hands' contact points (side -> (k, 3)) on their matching label;
    NaN when there are no contact points or the object carries no bimanual labels at all."""
    lab = np.asarray(labels).reshape(-1)
    if not np.isin(lab, (1, 2)).any():
        return float("nan")
    hits, total = 0, 0
    for side, pts in contacts.items():
        if pts is None:
            continue
        wanted = SINGLE_HAND_LABELS if single else HAND_LABELS[side]
        at = labels_at(pts, points, lab)
        hits += int(np.isin(at, wanted).sum())
        total += len(at)
    return hits / total if total else float("nan")


def sim_contacts_in_mesh_frame(contacts, rise: float, z_shift: float, tree: cKDTree, points: np.ndarray,
                               iterations: int = 5, max_shift: float = 0.03) -> np.ndarray:
    """Simulated contacts (k, 3) after the lift -> mesh frame: undo the ground shift and the rise,
    then refine a translation (at most ``max_shift`` m) that puts them onto the sampled surface."""
    c = np.asarray(contacts, float).reshape(-1, 3) - np.array([0.0, 0.0, z_shift + rise])
    t = np.zeros(3)
    for _ in range(iterations if len(c) else 0):
        _, idx = tree.query(c + t)
        t = np.clip(t + (points[idx] - (c + t)).mean(0), -max_shift, max_shift)
    return c + t


def _thin(points: np.ndarray, k: int, voxel: float = 0.005) -> np.ndarray:
    """Distinct contacts (one per ``voxel``-sized cell), evenly thinned to at most ``k``."""
    if len(points) == 0:
        return points
    _, first = np.unique(np.floor(points / voxel).astype(np.int64), axis=0, return_index=True)
    pts = points[np.sort(first)]
    return pts[np.linspace(0, len(pts) - 1, min(k, len(pts))).astype(int)]


def grasp_q1(contacts: dict[str, np.ndarray], rec, q1_cfg: Q1Config, tree: cKDTree, per_hand: int = 12) -> float:
    """Q1 over the pooled contacts (mesh frame) of all hands (at most ``per_hand`` distinct ones
    each), inward normals from the nearest of ``rec.points`` (``tree``), torques normalised by the
    object's radius ``rec.scale`` unless ``q1_cfg.torque_scale`` is set."""
    pts = [_thin(np.asarray(c, float).reshape(-1, 3), per_hand) for c in contacts.values()]
    pts = np.concatenate(pts) if pts else np.zeros((0, 3))
    if len(pts) < 2:
        return 0.0
    normals = -np.asarray(rec.normals, float)[tree.query(pts)[1]]
    q_cfg = q1_cfg if q1_cfg.torque_scale is not None else replace(q1_cfg, torque_scale=float(rec.scale))
    return q1_with_config(pts, normals, np.asarray(rec.center, float), q_cfg)
