"""Simulated bimanual contact annotation by 30 users and the vote that yields l_i in {0, 1, 2}.

Paper Sec. 4.1 ("Contact points annotation"): 30 users mark the contact areas of the right and
the left hand with a rectangular frame; the points inside are the contact points; labels follow
Sec. 3: l_i = 1 (right hand), 2 (left hand), 0 (otherwise). Each simulated user draws one
oriented box per hand (``hand_plans.user_boxes``), with their own jitter of centre, size and
orientation; some users choose an alternative plausible spot.

Vote (the paper does not say how 30 users' marks were merged; interpretation): with
r_i, q_i the numbers of users whose right / left box contains point i and
m = ceil(vote_threshold * n_users):
    l_i = 1  if r_i >= m and r_i > q_i
    l_i = 2  if q_i >= m and q_i > r_i
    l_i = 0  otherwise (ties included).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bigrasp.annotation.boxes import OrientedBox
from bigrasp.annotation.disturb import disturbed_user_mask, disturbed_vote_threshold, scramble_boxes
from bigrasp.annotation.hand_plans import PLANS, ObjectContext, user_boxes
from bigrasp.annotation.inputs import check_object
from bigrasp.errors import InputError


@dataclass
class BimanualConfig:
    """The simulated annotators; sizes in metres (a hand's contact area is ~10 x 7 cm)."""

    n_users: int = 30
    vote_threshold: float = 0.3   # share of users that must mark a point for a hand
    box_jitter: float = 0.25      # centre sd, as a fraction of the box half size per axis
    size_jitter: float = 0.15     # log-normal sd of each half size
    angle_jitter_deg: float = 10.0
    alt_spot_rate: float = 0.15   # share of users choosing an alternative plausible spot
    hand_half_size: tuple[float, float, float] = (0.05, 0.035, 0.025)
    max_box_fraction: float = 0.4  # half sizes at most this share of the object's radius
    disturbed_ratio: float = 3.0   # disturbed : accurate users in disturbed mode (Sec. 4.3)
    seed: int = 0

    def __post_init__(self) -> None:
        if self.n_users < 1:
            raise InputError("config bimanual", f"bimanual.n_users must be >= 1, got {self.n_users}")
        if not 0.0 < self.vote_threshold <= 1.0:
            raise InputError("config bimanual", f"bimanual.vote_threshold must be in (0, 1], got {self.vote_threshold}")
        for name in ("box_jitter", "size_jitter", "angle_jitter_deg", "seed"):
            if not getattr(self, name) >= 0:
                raise InputError("config bimanual", f"bimanual.{name} must be >= 0, got {getattr(self, name)}")
        if not 0.0 <= self.alt_spot_rate <= 1.0 or not self.max_box_fraction > 0:
            raise InputError("config bimanual", f"bimanual.alt_spot_rate must be in [0, 1] and bimanual.max_box_fraction "
                                                f"> 0, got {self.alt_spot_rate} and {self.max_box_fraction}")
        if self.disturbed_ratio < 0:
            raise InputError("config bimanual", f"bimanual.disturbed_ratio must be >= 0, got {self.disturbed_ratio}")


@dataclass
class BimanualResult:
    labels: np.ndarray       # (N,) int64 in {0, 1, 2}
    right_votes: np.ndarray  # (N,) int64, users whose right box holds the point
    left_votes: np.ndarray   # (N,) int64
    boxes: list[tuple[OrientedBox, OrientedBox]]  # per user (right, left), after any disturbance
    disturbed_users: np.ndarray = field(default=None)  # (n_users,) bool


def count_marks(boxes, points, normals) -> tuple[np.ndarray, np.ndarray]:
    """Per point, how many users' right boxes and left boxes contain it. (N,), (N,)"""
    right = np.zeros(len(points), dtype=np.int64)
    left = np.zeros(len(points), dtype=np.int64)
    for r_box, l_box in boxes:
        right += r_box.contains(points, normals)
        left += l_box.contains(points, normals)
    return right, left


def vote_labels(right_votes, left_votes, n_users: int, threshold: float) -> np.ndarray:
    """The vote of the module docstring: l_i in {0, 1, 2}. (N,) int64"""
    m = max(1, math.ceil(threshold * n_users - 1e-9))
    r, q = np.asarray(right_votes), np.asarray(left_votes)
    labels = np.zeros(r.shape, dtype=np.int64)
    labels[(r >= m) & (r > q)] = 1
    labels[(q >= m) & (q > r)] = 2
    return labels


def bimanual_labels(points, normals, part_ids, category: str, center, cfg: BimanualConfig | None = None,
                    rng: np.random.Generator | None = None, disturbed: bool = False) -> BimanualResult:
    """Simulate cfg.n_users annotators and vote the labels L (paper Sec. 3 and 4.1).

    ``disturbed=True`` is the robustness study's scrambled annotation (Sec. 4.3, see disturb.py).
    ``rng`` defaults to ``np.random.default_rng(cfg.seed)``.
    """
    cfg = cfg or BimanualConfig()
    rng = np.random.default_rng(cfg.seed) if rng is None else rng
    pts, nrm, ids, category = check_object(points, normals, part_ids, category)
    c = np.asarray(center, dtype=np.float64)
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise InputError("center", f"expected a finite (3,) vector, got shape {c.shape}")
    ctx = ObjectContext(points=pts, normals=nrm, part_ids=ids, center=c, plan=PLANS[category])
    boxes = [user_boxes(ctx, cfg, rng) for _ in range(cfg.n_users)]
    threshold = cfg.vote_threshold
    mask = np.zeros(cfg.n_users, dtype=bool)
    if disturbed:
        mask = disturbed_user_mask(cfg.n_users, cfg.disturbed_ratio, rng)
        boxes = scramble_boxes(boxes, mask, ctx, cfg, rng)
        threshold = disturbed_vote_threshold(cfg.vote_threshold, cfg.disturbed_ratio)
    right, left = count_marks(boxes, pts, nrm)
    labels = vote_labels(right, left, cfg.n_users, threshold)
    return BimanualResult(labels=labels, right_votes=right, left_votes=left, boxes=boxes, disturbed_users=mask)
