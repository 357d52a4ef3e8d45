"""The latent single-hand grasp preference that drives the simulated crowd workers.

It stands in for what Lau et al. (2016) asked online users about: "which of these two points
would you rather grasp with one hand?" (paper Sec. 4.1, "The single-handed grasp saliency
dataset"). The value is used only to simulate workers' choices; the training target is the
learning-to-rank fit over those choices (``rank_fit.py``), never this latent value.

Model (interpretation, the paper gives none): utility u_i = base(category, part_i) + m_i, where
``base`` is a per-category, per-part table (handles/grips high, bodies medium, rims, spouts and
tool heads low) and m_i is a smooth modulation that orders points within a part:
  * centrality  -W_CENTRAL * (d_i / r_part)^2, d_i the distance to the part's centroid and
    r_part the part's RMS radius (people grasp a part in its middle, not at its ends);
  * side-ness   +W_SIDE * (1 - |n_z|), hands wrap side walls, not tops and bottoms;
  * height      -W_HEIGHT * ((z_i - z_center) / R)^2, R the object's radius about its centre.
"""
from __future__ import annotations

import numpy as np

from bigrasp.annotation.inputs import check_object
from bigrasp.objects.parts import PART_NAMES

W_CENTRAL = 0.12
W_SIDE = 0.10
W_HEIGHT = 0.15
UNKNOWN_PREFERENCE = 0.5

DEFAULT_PART_PREFERENCE: dict[str, float] = {
    "body": 0.5, "handle": 0.9, "spout": 0.15, "rim": 0.25, "lid": 0.35,
    "knob": 0.55, "head": 0.2, "neck": 0.75, "base": 0.3, "flange": 0.6,
}

CATEGORY_PART_PREFERENCE: dict[str, dict[str, float]] = {
    "mug": {"handle": 0.9, "body": 0.6, "rim": 0.2, "base": 0.3},
    "pot": {"handle": 0.9, "body": 0.45, "rim": 0.25, "lid": 0.3, "knob": 0.6},
    "pan": {"handle": 0.95, "body": 0.35, "rim": 0.3, "base": 0.2},
    "tool": {"handle": 0.95, "body": 0.55, "head": 0.2},
    "kitchen_pot": {"handle": 0.9, "body": 0.4, "rim": 0.25, "lid": 0.3, "knob": 0.6},
    "vase": {"neck": 0.85, "body": 0.55, "rim": 0.3, "base": 0.35},
    "kettle": {"handle": 0.95, "body": 0.35, "spout": 0.1, "lid": 0.3, "knob": 0.5},
    "cad": {"flange": 0.65, "body": 0.5, "handle": 0.9},
}


def part_preference_table(category: str) -> np.ndarray:
    """Base preference per part id for ``category``: (len(PART_NAMES),) float."""
    table = dict(DEFAULT_PART_PREFERENCE)
    table.update(CATEGORY_PART_PREFERENCE.get(category, {}))
    return np.array([table[name] for name in PART_NAMES], dtype=np.float64)


def base_preference(part_ids: np.ndarray, category: str) -> np.ndarray:
    """Per-point base value from the part table; unknown parts get UNKNOWN_PREFERENCE. (N,)"""
    table = part_preference_table(category)
    return np.where(part_ids >= 0, table[np.clip(part_ids, 0, None)], UNKNOWN_PREFERENCE)


def part_centrality(points: np.ndarray, part_ids: np.ndarray) -> np.ndarray:
    """(d_i / r_part)^2 per point, where d_i is the distance to the own part's centroid. (N,)"""
    groups = part_ids + 1  # unknown (-1) becomes group 0
    n_groups = int(groups.max()) + 1
    count = np.bincount(groups, minlength=n_groups).astype(np.float64)
    centroid = np.stack([np.bincount(groups, points[:, k], n_groups) for k in range(3)], 1)
    centroid /= np.maximum(count, 1)[:, None]  # (G, 3)
    d2 = np.sum((points - centroid[groups]) ** 2, axis=1)  # (N,)
    rms = np.bincount(groups, d2, n_groups) / np.maximum(count, 1)  # (G,)
    return d2 / np.maximum(rms[groups], 1e-12)


def latent_preference(points, normals, part_ids, category: str, center=None) -> np.ndarray:
    """Latent one-hand grasp utility u_i (N,), larger = preferred (see module docstring).

    ``center`` defaults to the mean of the points when the centre of mass is not given.
    """
    pts, nrm, ids, category = check_object(points, normals, part_ids, category)
    c = pts.mean(axis=0) if center is None else np.asarray(center, dtype=np.float64)
    radius = max(float(np.max(np.linalg.norm(pts - c, axis=1))), 1e-9)
    central = np.minimum(part_centrality(pts, ids), 4.0)
    side = 1.0 - np.abs(nrm[:, 2])
    height = ((pts[:, 2] - c[2]) / radius) ** 2
    return base_preference(ids, category) - W_CENTRAL * central + W_SIDE * side - W_HEIGHT * height
