"""Bimanual contact points from the refined saliency map (paper Sec. 3.3 τ mask and Sec. 3.4 K-means).

This module is the paper's K-means reading (``inference.contacts.method=kmeans``, the ablation's
``kmeans_contacts``; the single-hand study's contacts). bigrasp's default contacts are the
hand-sized sets of :mod:`bigrasp.hand_contacts`, balanced as sets; :class:`ContactConfig` holds the
settings of both.

Rules chosen where the paper is silent (all in :class:`ContactConfig`):

* **Features.** K-means (K = 3, sklearn, seeded, ``n_init`` restarts) runs on
  ``concat(P, α · b_r)`` with P in the normalised frame (radius 1). With α = 2 the saliency
  column spans [0, 2], the same range as one coordinate of the unit-radius object, so saliency
  weighs as much as any one position axis.
* **Which cluster is which hand.** For each cluster c, ``frac_right[c]`` is the fraction of all
  right-labelled points (l̂ = 1) that fall in c; the right cluster is its argmax. Likewise the left
  cluster is the argmax of ``frac_left`` (l̂ = 2). Ties go to the lower cluster index
  (deterministic). The cluster(s) left over are "rest".
* **A hand with no labelled point at all** (BCPN labelled every salient point as one hand: 3 of the
  10 default test tools, screwdrivers whose shaft stays below τ) takes the most salient (highest
  mean b_r) cluster not taken by the other hand, *restricted to its points at least*
  ``min_separation`` (normalised units, default 1.0 = one object radius) *from the other hand's
  contact centre*; the next cluster when none of a cluster's points is that far; and the farthest
  ``min_points`` points not labelled as the other hand when no cluster has one. Without the
  distance rule K-means often cuts one large salient region (a screwdriver's handle) in two and the
  second hand landed on the first hand's spot (contact centres 1 cm apart; the two simulated hands
  then pushed each other off).
* **Shared cluster.** If both hands pick the same cluster (K-means grouped both salient regions
  together because they are far more salient than the rest), that cluster is split by the labels:
  each of its points goes to the hand whose labelled points (in that cluster) have the nearer
  centroid in position — one label-seeded 2-means assignment step.
* **Contacts.** A hand's contacts are the points of its cluster (or of its half of a shared one)
  with ``b_r ≥ τ`` that are not labelled as the *other* hand; if fewer than ``min_points`` pass,
  the ``min_points`` highest-saliency such points are used instead; a hand left with no point at
  all raises ``InputError``. Its centre is the mean of its contact points. The rest cluster(s)
  are returned (``rest_idx``) less any point a hand without labels took from them; the cluster that
  hand's points came from counts as its cluster.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from sklearn.cluster import KMeans
from threadpoolctl import threadpool_limits

from bigrasp.configs import require_positive, require_unit
from bigrasp.errors import InputError

RIGHT, LEFT = 1, 2


CONTACT_METHODS = ("patch", "kmeans")


@dataclass
class ContactConfig:
    method: str = "patch"       # patch: hand-sized sets around the refined pair (bigrasp.hand_patches),
    #                             kmeans: the K-means clusters of this module (the paper's reading)
    core_radius_m: float = 0.02  # patch: every point this close (geodesic) to the anchor
    reach_m: float = 0.04        # patch: and the hand's labelled points this close
    graph_k: int = 10            # patch: neighbours per point in the geodesic graph
    keep_right: bool = True      # patch: refine with the right hand at its most salient point first
    balance_off_sides: bool = True  # patch: when refinement cannot balance on BCPN's sides, move the left hand
    tau: float = 0.5            # saliency mask threshold τ (paper Sec. 3.3; value not given there)
    saliency_scale: float = 2.0  # α: weight of the saliency column in the K-means features
    n_clusters: int = 3         # paper: K = 3 (left, right, rest)
    n_init: int = 10
    min_points: int = 5
    min_separation: float = 1.0  # a hand without labels: its contacts at least this far from the other hand's
    seed: int = 0

    def validate(self) -> None:
        if self.method not in CONTACT_METHODS:
            raise ValueError(f"method {self.method!r} is not one of {CONTACT_METHODS}")
        if not 0 < self.core_radius_m <= self.reach_m:
            raise ValueError(f"need 0 < core_radius_m <= reach_m, got {self.core_radius_m} and {self.reach_m}")
        if self.graph_k < 1:
            raise ValueError(f"graph_k must be >= 1, got {self.graph_k}")
        require_unit(self, "inference.contacts", ("tau",))
        require_positive(self, "inference.contacts", ("saliency_scale", "n_clusters", "n_init", "min_points"))
        require_positive(self, "inference.contacts", ("min_separation", "seed"), allow_zero=True)


@dataclass
class Contacts:
    left_idx: np.ndarray        # (n_l,) int64 indices into the point cloud
    right_idx: np.ndarray       # (n_r,)
    rest_idx: np.ndarray        # (n_rest,) points of the third cluster
    left_center: np.ndarray     # (3,) mean of the left contacts (frame of the input points)
    right_center: np.ndarray    # (3,)


def saliency_mask(b, tau: float) -> np.ndarray:
    """The bimanual saliency mask m_i = [b_i ≥ τ] (paper Sec. 3.3)."""
    return np.asarray(b) >= tau


def mask_labels(labels, b, tau: float) -> np.ndarray:
    """l_i · m_i: predicted labels with every point below τ set to 0 (paper Sec. 3.3)."""
    return np.where(saliency_mask(b, tau), np.asarray(labels), 0).astype(np.int64)


def _check_inputs(points, b, labels) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise InputError("points", f"expected (N, 3) points, got shape {p.shape}")
    b = np.asarray(b, dtype=np.float64).reshape(-1)
    lab = np.asarray(labels).reshape(-1).astype(np.int64)
    if b.shape[0] != p.shape[0] or lab.shape[0] != p.shape[0]:
        raise InputError("saliency", "points, saliency and labels must have the same length")
    if not np.isfinite(p).all() or not np.isfinite(b).all():
        raise InputError("points", "points and saliency must be finite")
    return p, b, lab


def cluster_points(points: np.ndarray, b: np.ndarray, cfg: ContactConfig) -> np.ndarray:
    """K-means cluster id (N,) of each point on concat(P, α·b)."""
    if points.shape[0] < cfg.n_clusters:
        raise InputError("points", f"need at least {cfg.n_clusters} points to cluster")
    feats = np.concatenate([points, cfg.saliency_scale * b[:, None]], axis=1)  # (N, 4)
    km = KMeans(n_clusters=cfg.n_clusters, n_init=cfg.n_init, random_state=cfg.seed)
    with threadpool_limits(1):  # OpenMP spin-waits on busy cores: 4 s vs 0.07 s for 5000 points
        return km.fit_predict(feats).astype(np.int64)


def _hand_scores(cluster: np.ndarray, lab: np.ndarray, hand: int, k: int) -> np.ndarray | None:
    """(k,) fraction of the hand's labelled points per cluster; ``None`` if it has none."""
    is_hand = lab == hand
    return np.bincount(cluster[is_hand], minlength=k) / is_hand.sum() if is_hand.any() else None


def _most_salient(cluster: np.ndarray, b: np.ndarray, k: int, exclude: int | None) -> int:
    mean_b = np.bincount(cluster, weights=b, minlength=k) / np.maximum(np.bincount(cluster, minlength=k), 1)
    if exclude is not None:
        mean_b[exclude] = -np.inf
    return int(np.argmax(mean_b))


def assign_hands(cluster: np.ndarray, b: np.ndarray, lab: np.ndarray, k: int) -> tuple[int, int]:
    """(right cluster, left cluster); equal when both hands' labels sit mostly in one cluster. A hand
    without labelled points gets the most salient cluster not taken by the other (see
    :func:`separated_members` for how its points are then chosen)."""
    sr, sl = _hand_scores(cluster, lab, RIGHT, k), _hand_scores(cluster, lab, LEFT, k)
    if sr is None and sl is None:
        r = _most_salient(cluster, b, k, None)
        return r, _most_salient(cluster, b, k, r)
    if sr is None:
        l = int(np.argmax(sl))
        return _most_salient(cluster, b, k, l), l
    r = int(np.argmax(sr))
    return r, int(np.argmax(sl)) if sl is not None else _most_salient(cluster, b, k, r)


def separated_members(points: np.ndarray, cluster: np.ndarray, b: np.ndarray, lab: np.ndarray,
                      taken: int, other_centre: np.ndarray, other: int, cfg: ContactConfig
                      ) -> tuple[int, np.ndarray]:
    """(cluster, candidate points) of a hand without labelled points: the points of the most
    salient cluster other than ``taken`` that lie at least ``cfg.min_separation`` from
    ``other_centre`` (the other hand's contact centre), trying the clusters by falling mean b; the
    farthest ``cfg.min_points`` points not labelled ``other`` (cluster -1) when no cluster has one."""
    k = cfg.n_clusters
    far = np.linalg.norm(points - other_centre, axis=1) >= cfg.min_separation
    mean_b = np.bincount(cluster, weights=b, minlength=k) / np.maximum(np.bincount(cluster, minlength=k), 1)
    for c in np.argsort(-mean_b, kind="stable"):
        members = np.flatnonzero((cluster == c) & far & (lab != other))
        if c != taken and members.size:
            return int(c), members
    free = np.flatnonzero(lab != other)
    dist = np.linalg.norm(points[free] - other_centre, axis=1)
    return -1, free[np.argsort(-dist, kind="stable")[: cfg.min_points]]


def split_shared_cluster(points: np.ndarray, members: np.ndarray, lab: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray]:
    """(right members, left members) of one cluster holding both hands' labels: each point goes
    to the nearer of the two labelled centroids (a hand without labels here gets nothing)."""
    right, left = members[lab[members] == RIGHT], members[lab[members] == LEFT]
    if right.size == 0 or left.size == 0:
        return (members, members[:0]) if left.size == 0 else (members[:0], members)
    cr, cl = points[right].mean(axis=0), points[left].mean(axis=0)
    d_r = np.linalg.norm(points[members] - cr, axis=1)
    d_l = np.linalg.norm(points[members] - cl, axis=1)
    return members[d_r <= d_l], members[d_r > d_l]


def _select_contacts(members: np.ndarray, b: np.ndarray, lab: np.ndarray, other: int,
                     cfg: ContactConfig) -> np.ndarray:
    members = members[lab[members] != other]
    keep = members[b[members] >= cfg.tau]
    if keep.size >= min(cfg.min_points, members.size):
        return np.sort(keep)
    return np.sort(members[np.argsort(-b[members], kind="stable")[: cfg.min_points]])


def extract_contacts(points, b_refined, labels_pred, cfg: ContactConfig | None = None) -> Contacts:
    """Left/right contact points by K-means on (P, α·B_r) with hand assignment from the predicted
    labels (paper Sec. 3.4; the rules are in the module docstring)."""
    cfg = cfg or ContactConfig()
    p, b, lab = _check_inputs(points, b_refined, labels_pred)
    cluster = cluster_points(p, b, cfg)
    r, l = assign_hands(cluster, b, lab, cfg.n_clusters)
    if r == l:
        right_m, left_m = split_shared_cluster(p, np.flatnonzero(cluster == r), lab)
    else:
        right_m, left_m = np.flatnonzero(cluster == r), np.flatnonzero(cluster == l)
    right = _select_contacts(right_m, b, lab, LEFT, cfg)
    left = _select_contacts(left_m, b, lab, RIGHT, cfg)
    if not (lab == LEFT).any() and right.size:   # no left label: the left hand away from the right one
        l, left_m = separated_members(p, cluster, b, lab, r, p[right].mean(axis=0), RIGHT, cfg)
        left = _select_contacts(left_m, b, lab, RIGHT, cfg)
    elif not (lab == RIGHT).any() and left.size:
        r, right_m = separated_members(p, cluster, b, lab, l, p[left].mean(axis=0), LEFT, cfg)
        right = _select_contacts(right_m, b, lab, LEFT, cfg)
    if right.size == 0 or left.size == 0:
        raise InputError("saliency", "contact extraction found no point for one hand")
    rest = np.setdiff1d(np.flatnonzero((cluster != r) & (cluster != l)), np.concatenate([left, right]))
    return Contacts(left_idx=left, right_idx=right, rest_idx=rest,
                    left_center=p[left].mean(axis=0), right_center=p[right].mean(axis=0))
