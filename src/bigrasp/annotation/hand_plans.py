"""Where a simulated user puts each hand: per-category plans and the seed-point rules.

The paper's observation (Sec. 1, Fig. 1): "the contact position of right hand is generally
located in the functional area of object, while the corresponding contact position of left
hand would be selected to assist in grasping balance or support." Encoded as:

* right hand: on the functional part (``HandPlan.right``), at the region point nearest the
  region's centroid (the middle of the handle / grip / neck);
* left hand: on the support region (``HandPlan.left``), at the point that balances the right
  hand about the gravity line through the centre of mass c: with h the unit direction from c to
  the right seed (horizontal for upright objects, 3-D for tools and vases) and t_r its distance
  along h, the left seed minimises |(p-c).h + t_r| + W_PERP |lateral offset| (+ W_Z |z - z_r|
  for upright objects), i.e. it lies opposite the right hand, so their midpoint is near c;
* ``split`` plans (kitchen pot's two handles, CAD's two flanges) cut that part in two along its
  principal axis; the right hand takes the half with the larger mean x, the left the other;
* an "alternative" user (probability ``alt_spot_rate``) swaps the halves of a split plan or
  uses ``alt_left`` as the left region;
* a missing region falls back to all points (right seed: the end of the principal axis with
  larger x + z, i.e. the +x end of a long object, the top of a tall one).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bigrasp.annotation.boxes import WRAPPED_PARTS, OrientedBox, fit_hand_box
from bigrasp.objects.parts import PART_ID

W_PERP = 0.5
W_Z = 0.5


@dataclass(frozen=True)
class HandPlan:
    right: tuple[str, ...]
    left: tuple[str, ...]
    upright: bool = True
    split: str | None = None
    alt_left: tuple[str, ...] | None = None


PLANS: dict[str, HandPlan] = {
    "mug": HandPlan(("handle",), ("body",), alt_left=("rim",)),
    "kettle": HandPlan(("handle",), ("body",), alt_left=("lid", "knob")),
    "pot": HandPlan(("handle",), ("body",), alt_left=("rim",)),
    "pan": HandPlan(("handle",), ("rim",), alt_left=("body",)),
    "tool": HandPlan(("handle",), ("head",), upright=False, alt_left=("body",)),
    "kitchen_pot": HandPlan(("handle",), ("handle",), split="handle", alt_left=("rim",)),
    "vase": HandPlan(("neck",), ("body", "base"), upright=False, alt_left=("body",)),
    "cad": HandPlan(("flange",), ("flange",), upright=False, split="flange", alt_left=("body",)),
}


@dataclass
class ObjectContext:
    points: np.ndarray   # (N, 3)
    normals: np.ndarray  # (N, 3)
    part_ids: np.ndarray  # (N,)
    center: np.ndarray   # (3,)
    plan: HandPlan

    def mask(self, names: tuple[str, ...]) -> np.ndarray:
        return np.isin(self.part_ids, [PART_ID[n] for n in names])


def split_halves(points: np.ndarray, region: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cut ``region`` in two along its principal axis; first = the half with larger mean x."""
    idx = np.flatnonzero(region)
    if len(idx) < 2:
        return region.copy(), region.copy()
    sub = points[idx] - points[idx].mean(axis=0)
    axis = np.linalg.svd(sub, full_matrices=False)[2][0]
    side = sub @ axis > 0
    a, b = np.zeros_like(region), np.zeros_like(region)
    a[idx[side]], b[idx[~side]] = True, True
    if points[a].mean(axis=0)[0] < points[b].mean(axis=0)[0]:
        a, b = b, a
    return a, b


def right_seed(ctx: ObjectContext, region: np.ndarray, fallback: bool) -> int:
    """Region point nearest the region centroid; the principal-axis end for the fallback."""
    idx = np.flatnonzero(region)
    pts = ctx.points[idx]
    if fallback:
        axis = np.linalg.svd(pts - pts.mean(axis=0), full_matrices=False)[2][0]
        axis = axis if axis @ np.array([1.0, 0.0, 1.0]) >= 0 else -axis  # +x end, or top
        return int(idx[np.argmax(pts @ axis)])
    return int(idx[np.argmin(np.linalg.norm(pts - pts.mean(axis=0), axis=1))])


def balancing_seed(ctx: ObjectContext, region: np.ndarray, right_point: np.ndarray) -> int:
    """Region point opposite ``right_point`` about the gravity line (module docstring)."""
    rel_r = right_point - ctx.center
    if ctx.plan.upright:
        rel_r = rel_r * np.array([1.0, 1.0, 0.0])
    t_r = float(np.linalg.norm(rel_r))
    h = rel_r / t_r if t_r > 1e-9 else np.array([1.0, 0.0, 0.0])
    idx = np.flatnonzero(region)
    rel = ctx.points[idx] - ctx.center
    if ctx.plan.upright:
        rel[:, 2] = 0.0
    along = rel @ h
    lateral = np.linalg.norm(rel - along[:, None] * h, axis=1)
    score = np.abs(along + t_r) + W_PERP * lateral
    if ctx.plan.upright:
        score += W_Z * np.abs(ctx.points[idx, 2] - right_point[2])
    return int(idx[np.argmin(score)])


def user_regions(ctx: ObjectContext, alt: bool, rng) -> tuple[np.ndarray, np.ndarray, tuple, tuple]:
    """(right mask, left mask, right part names, left part names) for one user."""
    plan = ctx.plan
    right, left = ctx.mask(plan.right), ctx.mask(plan.left)
    left_names = plan.left
    if plan.split is not None:
        right, left = split_halves(ctx.points, ctx.mask((plan.split,)))
    use_alt_left = alt and plan.alt_left is not None and (plan.split is None or rng.random() < 0.5)
    if alt and plan.split is not None and not use_alt_left:
        right, left = left, right
    if use_alt_left and ctx.mask(plan.alt_left).any():
        left, left_names = ctx.mask(plan.alt_left), plan.alt_left
    return right, left, plan.right, left_names


def user_boxes(ctx: ObjectContext, cfg, rng: np.random.Generator) -> tuple[OrientedBox, OrientedBox]:
    """One user's (right box, left box) on the object (cfg: a BimanualConfig)."""
    alt = rng.random() < cfg.alt_spot_rate
    right, left, r_names, l_names = user_regions(ctx, alt, rng)
    r_fallback, l_fallback = not right.any(), not left.any()
    all_pts = np.ones(len(ctx.points), dtype=bool)
    right = all_pts if r_fallback else right
    left = all_pts if l_fallback else left
    half = np.minimum(np.asarray(cfg.hand_half_size, float), cfg.max_box_fraction * radius(ctx))
    r_idx = right_seed(ctx, right, r_fallback)
    l_idx = balancing_seed(ctx, left, ctx.points[r_idx])
    jit = (cfg.box_jitter, cfg.size_jitter, cfg.angle_jitter_deg)
    r_box = fit_hand_box(r_idx, right, ctx.points, ctx.normals, is_wrapped(r_names, r_fallback), half, rng, *jit)
    l_box = fit_hand_box(l_idx, left, ctx.points, ctx.normals, is_wrapped(l_names, l_fallback), half, rng, *jit)
    return r_box, l_box


def is_wrapped(names: tuple[str, ...], fallback: bool) -> bool:
    return (not fallback) and all(n in WRAPPED_PARTS for n in names)


def radius(ctx: ObjectContext) -> float:
    return float(np.max(np.linalg.norm(ctx.points - ctx.center, axis=1)))
