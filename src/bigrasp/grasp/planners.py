"""Baseline contact planners for the comparison of paper Fig. 9 / Sec. 4.4.

Each baseline only chooses the two hands' target contact sets; the grasp itself then comes from the
same optimiser (``bigrasp.grasp.optimise``) as the method's own contacts.

- ``force_closure_sampling_targets``: Vahrenkamp et al. 2011 style, sample contact patches over the
  whole surface and keep the pair with the best grasp-wrench-space score.
- ``two_slice_split_targets``: Rojas-de-Silva et al. 2016 style, split the object by a plane through
  the centre of mass perpendicular to its longest horizontal axis and pick one patch per half.
- ``single_hand_targets``: the single-handed baseline, the top-saliency region of S (around its
  most salient point, or a seed of ``salient_seeds``: the study's ``single_target_holdable``).

Scoring (interpretation): every pair is first ranked by normal opposition (antipodality of the
patches' mean inward normals along the line joining them); the ``q1_shortlist`` best are then
re-ranked by the generalised Q1 of ``bigrasp.grasp.quality`` about the centre of mass, when that
module is available, with antipodality breaking ties. Left/right: a person facing the object with
its longest horizontal axis (sign chosen to agree with +x) running left to right; the patch with the
smaller coordinate on that axis is the left hand's.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bigrasp.errors import InputError

try:
    from bigrasp.grasp.quality import q1 as _q1
except ImportError:  # the simulation engineer's module may be absent in a partial checkout
    _q1 = None


@dataclass
class PlannerConfig:
    patch_radius: float = 0.03     # m: a hand-contact patch around a sampled centre
    patch_points: int = 16         # at most this many target points per patch
    n_candidates: int = 48         # sampled patch centres (per half for the two-slice planner)
    min_separation: float = 0.08   # m: two hands' patches at least a palm width apart
    q1_shortlist: int = 12         # pairs re-ranked by Q1
    q1_points: int = 4             # contacts per patch passed to Q1
    mu: float = 0.5

    def validate(self) -> None:
        from bigrasp.configs import require_positive
        require_positive(self, "grasp.study.planner", ("patch_radius", "patch_points", "n_candidates", "q1_shortlist",
                                                       "q1_points", "mu"))
        require_positive(self, "grasp.study.planner", ("min_separation",), allow_zero=True)


def _check(points, normals) -> tuple[np.ndarray, np.ndarray]:
    p, n = np.asarray(points, float), np.asarray(normals, float)
    if p.ndim != 2 or p.shape[1] != 3 or n.shape != p.shape or len(p) < 2:
        raise InputError("points", f"expected (N, 3) points and normals with N >= 2, got {p.shape}, {n.shape}")
    return p, n / np.clip(np.linalg.norm(n, axis=1, keepdims=True), 1e-12, None)


def longest_horizontal_axis(points: np.ndarray) -> np.ndarray:
    """Unit (3,) principal axis of the points' (x, y) spread, z = 0, signed to agree with +x."""
    xy = points[:, :2] - points[:, :2].mean(axis=0)
    _, vecs = np.linalg.eigh(xy.T @ xy)
    a = np.array([vecs[0, -1], vecs[1, -1], 0.0])
    return a if a[0] >= 0 else -a


def patch(points: np.ndarray, center_index: int, cfg: PlannerConfig) -> np.ndarray:
    """Indices of the (at most ``patch_points``) samples nearest the centre within ``patch_radius``."""
    d = np.linalg.norm(points - points[center_index], axis=1)
    order = np.argsort(d)[: cfg.patch_points]
    return order[d[order] <= cfg.patch_radius]


def antipodal_scores(points: np.ndarray, normals: np.ndarray, ci: np.ndarray, cj: np.ndarray) -> np.ndarray:
    """Normal opposition of centre pairs (ci[k], cj[k]): mean of n_i . u and n_j . (-u) with inward
    normals n and u the unit vector from i to j; 1 for perfectly antipodal contacts."""
    u = points[cj] - points[ci]
    u /= np.clip(np.linalg.norm(u, axis=1, keepdims=True), 1e-12, None)
    inward_i, inward_j = -normals[ci], -normals[cj]
    return 0.5 * ((inward_i * u).sum(1) - (inward_j * u).sum(1))


def _pair_q1(points, normals, pi: np.ndarray, pj: np.ndarray, com, cfg: PlannerConfig) -> float:
    if _q1 is None:
        return 0.0
    sub = np.concatenate([pi[:: max(1, len(pi) // cfg.q1_points)][: cfg.q1_points],
                          pj[:: max(1, len(pj) // cfg.q1_points)][: cfg.q1_points]])
    return float(_q1(points[sub], -normals[sub], com, mu=cfg.mu))


def best_pair(points, normals, ci: np.ndarray, cj: np.ndarray, com, cfg: PlannerConfig) -> tuple[int, int]:
    """The (centre_i, centre_j) pair with the best score among candidate pairs ci[k], cj[k]."""
    far = np.linalg.norm(points[ci] - points[cj], axis=1) >= cfg.min_separation
    if far.any():
        ci, cj = ci[far], cj[far]
    anti = antipodal_scores(points, normals, ci, cj)
    short = np.argsort(-anti)[: cfg.q1_shortlist]
    q = np.array([_pair_q1(points, normals, patch(points, ci[k], cfg), patch(points, cj[k], cfg), com, cfg)
                  for k in short])
    k = short[np.lexsort((-anti[short], -q))[0]]
    return int(ci[k]), int(cj[k])


def _left_right(points, i: int, j: int, cfg: PlannerConfig) -> tuple[np.ndarray, np.ndarray]:
    axis = longest_horizontal_axis(points)
    a, b = points[patch(points, i, cfg)], points[patch(points, j, cfg)]
    return (a, b) if a.mean(axis=0) @ axis <= b.mean(axis=0) @ axis else (b, a)


def force_closure_sampling_targets(points, normals, rng: np.random.Generator, com=None,
                                   cfg: PlannerConfig | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(left targets (k, 3), right targets (m, 3)) from sampled patch pairs anywhere on the surface."""
    cfg = cfg or PlannerConfig()
    p, n = _check(points, normals)
    com = p.mean(axis=0) if com is None else np.asarray(com, float)
    centres = rng.choice(len(p), size=min(cfg.n_candidates, len(p)), replace=False)
    ii, jj = np.triu_indices(len(centres), k=1)
    i, j = best_pair(p, n, centres[ii], centres[jj], com, cfg)
    return _left_right(p, i, j, cfg)


def two_slice_split_targets(points, normals, rng: np.random.Generator | None = None, com=None,
                            cfg: PlannerConfig | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(left targets, right targets): one patch in each half of the object split by the plane through
    the centre of mass perpendicular to the longest horizontal axis (left = negative half)."""
    cfg = cfg or PlannerConfig()
    rng = rng or np.random.default_rng(0)
    p, n = _check(points, normals)
    com = p.mean(axis=0) if com is None else np.asarray(com, float)
    side = (p - com) @ longest_horizontal_axis(p)
    neg, pos = np.flatnonzero(side < 0), np.flatnonzero(side >= 0)
    if len(neg) == 0 or len(pos) == 0:
        raise InputError("points", "the split plane through the centre of mass leaves one half empty")
    ci = rng.choice(neg, size=min(cfg.n_candidates, len(neg)), replace=False)
    cj = rng.choice(pos, size=min(cfg.n_candidates, len(pos)), replace=False)
    i, j = best_pair(p, n, np.repeat(ci, len(cj)), np.tile(cj, len(ci)), com, cfg)
    keep_l = patch(p, i, cfg)
    keep_r = patch(p, j, cfg)
    # each hand keeps only the targets in its own half
    return p[keep_l[side[keep_l] < 0]], p[keep_r[side[keep_r] >= 0]]


SALIENT_QUANTILE = 0.8   # the single hand's salient region: S at least this quantile over the object


def single_hand_targets(points, saliency, radius: float = 0.05, quantile: float = SALIENT_QUANTILE,
                        max_points: int = 256, seed: int | None = None) -> np.ndarray:
    """(k, 3) targets for the single-handed baseline: around the most salient point (or the sample
    ``seed``), the samples within ``radius`` whose saliency is at least the ``quantile`` of S over
    the object, at most ``max_points`` nearest it (the defaults are ``GraspStudyConfig``'s
    ``single_target_*``)."""
    p, s = np.asarray(points, float), np.asarray(saliency, float).reshape(-1)
    if p.ndim != 2 or p.shape[1] != 3 or len(s) != len(p) or len(p) == 0:
        raise InputError("saliency", f"expected (N, 3) points and (N,) saliency, got {p.shape}, {s.shape}")
    seed = int(np.argmax(s)) if seed is None else int(seed)
    d = np.linalg.norm(p - p[seed], axis=1)
    keep = np.flatnonzero((d <= radius) & (s >= np.quantile(s, quantile)))
    keep = keep[np.argsort(d[keep])][:max_points]
    return p[keep]


def salient_seeds(points, saliency, quantile: float = SALIENT_QUANTILE, spacing: float = 0.01,
                  max_seeds: int = 64) -> np.ndarray:
    """Sample indices (at most ``max_seeds``) of the salient region (saliency at least its
    ``quantile`` over the object), most salient first, each at least ``spacing`` from every one
    before it: the centres, in order of preference, of the single hand's candidate patches
    (``single_hand_targets(seed=...)``). The first is the most salient sample."""
    p, s = np.asarray(points, float), np.asarray(saliency, float).reshape(-1)
    order = np.argsort(-s, kind="stable")
    order = order[s[order] >= np.quantile(s, quantile)]
    kept: list[int] = []
    for i in order:
        if len(kept) >= max_seeds:
            break
        if not kept or np.min(np.linalg.norm(p[kept] - p[i], axis=1)) >= spacing:
            kept.append(int(i))
    return np.asarray(kept, dtype=np.int64)
