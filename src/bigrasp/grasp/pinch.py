"""Pinch grasps: the thumb on one face of a thin part and the index and middle fingers on the other.

A part lying flat (a screwdriver's handle, a hammer's grip) or a thin wall (a pan's rim) is picked up
by people with a pinch from above. ContactGrasp's attraction pulls every pad to its nearest target,
so its poses touch such parts from one side only, and a flat tool never lifts (0/10 test tools
under the paper's protocol). ``pinch_points`` finds two opposite faces near a hand's targets; the
optimiser then draws the thumb to one and the fingers to the other (``energy.pinch_energy``) from
above, with the support plane in its penetration term (``pinch_opt``). The grasp study uses these
poses as a second family for its simulated check (``VerifyConfig.pinch``).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from bigrasp.grasp.optimise import optimise_hand_candidates, optimise_hands_candidates
from bigrasp.grasp.problem import GraspOptConfig
from bigrasp.grasp.types import HandGrasp


# samples near the targets scored at most (evenly strided beyond): a 5000-point prediction of a small
# object would otherwise build several (5000, 5000, 3) arrays, 600 MB each; the quick profile's
# 2048-point records never reach it
MAX_SAMPLES = 2048


@dataclass
class PinchConfig:
    radius: float = 0.03        # m around the targets' centroid where the two faces are sought
    min_width: float = 0.006    # m between the faces (thinner: the pads cannot tell the faces apart)
    max_width: float = 0.06     # m, a comfortable thumb-index aperture
    antipodal_cos: float = 0.8  # each face's normal within about 37 degrees of the pinch axis
    min_height: float = 0.009   # m both points lie above the support plane: a finger pad's radius
    # the pinch term's weight in the family's energy (``pinch_opt``): at 1 the force-closure and
    # contact terms outweigh it and the pads end 3-13 cm from their faces; at 30, 8-28 mm. Neither
    # this nor ``aligned_roll`` lifted more on the validation split (docs/grasp_synthesis.md, Families)
    weight: float = 1.0
    # each seed rolled so that its thumb starts on the thumb's face (init.pinch_rotations); off: a
    # uniform roll about the palm normal, as the other seeds from above
    aligned_roll: bool = False

    def validate(self) -> None:
        if not 0.0 < self.min_width < self.max_width or self.radius <= 0:
            raise ValueError(f"pinch needs 0 < min_width < max_width and radius > 0, got {self.min_width}, "
                             f"{self.max_width} and {self.radius}")
        if self.weight <= 0:
            raise ValueError(f"pinch.weight must be > 0, got {self.weight}")
        if not 0.0 < self.antipodal_cos <= 1.0 or self.min_height < 0:
            raise ValueError(f"pinch.antipodal_cos must be in (0, 1] and pinch.min_height >= 0, got "
                             f"{self.antipodal_cos} and {self.min_height}")


def pinch_points(targets: np.ndarray, points: np.ndarray, normals: np.ndarray, cfg: PinchConfig,
                 center: np.ndarray | None = None) -> np.ndarray | None:
    """(2, 3) surface points of a pinch near ``targets`` (K, 3), the thumb's first, or None.

    Among the samples (``points``, outward ``normals``) within ``cfg.radius`` of the targets'
    centroid: the pairs whose segment leaves the first point along its inward normal and reaches
    the second along its outward normal (both within ``antipodal_cos``), ``min_width``-``max_width``
    apart, both ``min_height`` above the lowest sample (the support plane). The best has the most
    horizontal pinch axis (friction then carries the weight), faces that oppose most squarely (on a
    lying cylinder: its sides at mid-height, not nearer the top) and lies nearest the centroid.
    The thumb takes the point horizontally nearer to ``center`` (the object's centre, default the
    samples' mean)."""
    targets, points, normals = (np.asarray(a, float).reshape(-1, 3) for a in (targets, points, normals))
    c = targets.mean(axis=0)
    ground = points[:, 2].min()
    near = np.flatnonzero((np.linalg.norm(points - c, axis=1) < cfg.radius)
                          & (points[:, 2] - ground >= cfg.min_height))
    if len(near) < 2:
        return None
    if len(near) > MAX_SAMPLES:       # every pair is scored: (n, n, 3) arrays, 100 MB each at 2048
        near = near[np.linspace(0, len(near) - 1, MAX_SAMPLES).round().astype(int)]
    P, N = points[near], normals[near]
    d = P[None, :] - P[:, None]                                   # (n, n, 3): from i to j
    w = np.linalg.norm(d, axis=-1)
    u = d / np.maximum(w, 1e-12)[..., None]
    cos = np.minimum(np.einsum("ijk,ik->ij", u, -N), np.einsum("ijk,jk->ij", u, N))
    ok = (w > cfg.min_width) & (w < cfg.max_width) & (cos > cfg.antipodal_cos)
    if not ok.any():
        return None
    mid = 0.5 * (P[:, None] + P[None, :])
    score = np.abs(u[..., 2]) + 2.0 * (1.0 - cos) + np.linalg.norm(mid - c, axis=-1) / cfg.radius
    i, j = np.unravel_index(np.argmin(np.where(ok, score, np.inf)), ok.shape)
    ref = points.mean(axis=0) if center is None else np.asarray(center, float)
    a, b = P[i], P[j]
    if np.linalg.norm((b - ref)[:2]) < np.linalg.norm((a - ref)[:2]):
        a, b = b, a
    return np.stack([a, b])


def pinch_opt(opt: GraspOptConfig, weight: float = 1.0, aligned_roll: bool = False) -> GraspOptConfig:
    """``opt`` as the pinch family runs it: every seed from above; the pinch term, with the thumb's
    pad facing the fingers' (``weights.pad_opposition``), in place of the attraction and palm terms;
    the support plane (a pinch reaches down to the table); twice the steps and no closing phase,
    which would curl the fingers past the faces; ``aligned_roll``: seeds with the thumb on its face.
    Measured on a lying screwdriver's handle alone: the pads end 4.5 mm from their faces on average
    (9 mm with 150 steps, 15 mm with the closing phase). Among the study's other terms (force
    closure, contact) weight 1 leaves the first kept candidate's pads 3-13 cm from their faces on
    the validation objects; 30 brings them to 8-28 mm, 30 with the aligned roll to 5-21 mm."""
    weights = replace(opt.weights, attraction=0.0, palm=0.0, pinch=weight, pad_opposition=0.05)
    return replace(opt, weights=weights, init_top_fraction=1.0, top_k_from_above=0, support_plane=True,
                   steps=2 * opt.steps, close_steps=0, init_pinch_roll=aligned_roll)


def pinch_family(sides_targets: list[tuple[str, np.ndarray]], points: np.ndarray, normals: np.ndarray,
                 opt: GraspOptConfig, cfg: PinchConfig, com=None) -> list[tuple[np.ndarray, GraspOptConfig] | None]:
    """For each (side, targets): the pinch family's optimiser problem, (the two ``pinch_points``
    near its targets, ``pinch_opt`` of ``opt``), or None where its targets have no pinch."""
    popt = pinch_opt(opt, cfg.weight, cfg.aligned_roll)
    pairs = [pinch_points(t, points, normals, cfg, com) for _, t in sides_targets]
    return [None if pp is None else (pp, popt) for pp in pairs]


def pinch_hands(sides_targets: list[tuple[str, np.ndarray]], points: np.ndarray, normals: np.ndarray, obj,
                opt: GraspOptConfig, cfg: PinchConfig, com=None) -> list[list[HandGrasp] | None]:
    """For each (side, targets): that hand's best-first pinch poses (``pinch_opt``'s optimiser on the
    two ``pinch_points`` near its targets on the samples ``points``/``normals``), or None where its
    targets have no pinch. ``obj`` is the optimiser's surface, as for ``optimise_hand_candidates``;
    two pinching hands run as one stacked batch."""
    return optimise_pinch_family([s for s, _ in sides_targets],
                                 pinch_family(sides_targets, points, normals, opt, cfg, com), obj, com)


def optimise_pinch_family(sides: list[str], setups: list[tuple[np.ndarray, GraspOptConfig] | None], obj,
                          com=None) -> list[list[HandGrasp] | None]:
    """``pinch_hands`` from each side's ``pinch_family`` setup (None: no pinch for that side)."""
    out: list[list[HandGrasp] | None] = [None] * len(setups)
    have = [k for k, su in enumerate(setups) if su is not None]
    mark = lambda gs: [replace(g, family="pinch") for g in gs]  # noqa: E731
    if len(have) == 2 and sides == ["left", "right"]:
        (gl, _), (gr, _) = optimise_hands_candidates(setups[0][0], setups[1][0], obj, setups[0][1], com=com)
        return [mark(gl), mark(gr)]
    for k in have:
        out[k] = mark(optimise_hand_candidates(sides[k], setups[k][0], obj, setups[k][1], com=com)[0])
    return out
