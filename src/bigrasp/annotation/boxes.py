"""Oriented boxes: the rectangular frames the simulated users draw around a hand's contact area.

The paper's users mark each hand's contact area with a rectangular frame in CloudCompare and
"the points located in the contact area are the contact points" (Sec. 4.1). A frame on a screen
selects what the user sees, so a box fitted to a surface patch (body wall, rim, base) carries a
``facing`` direction and only marks points whose normal is within ~100 deg of it (the
visible side, not the inner wall behind it; FACING_COS = cos(~100 deg) lets edge-on walls
through, as a frame drawn over a rim also takes the tops of its walls); a box around a part the hand wraps (handle, neck,
spout, head, knob, flange) has ``facing=None`` and marks every point inside.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

WRAPPED_PARTS = ("handle", "neck", "spout", "head", "knob", "flange")
FACING_COS = -0.17


@dataclass
class OrientedBox:
    center: np.ndarray      # (3,)
    axes: np.ndarray        # (3, 3) rows are orthonormal box axes
    half_sizes: np.ndarray  # (3,) half extents along the rows of ``axes``
    facing: np.ndarray | None = None  # (3,) visible-side direction, None = no normal test

    def contains(self, points: np.ndarray, normals: np.ndarray | None = None) -> np.ndarray:
        """Boolean mask of the points inside (and, with ``facing``, facing the viewer). (N,)"""
        local = (np.asarray(points) - self.center) @ self.axes.T  # (N, 3)
        inside = np.all(np.abs(local) <= self.half_sizes, axis=1)
        if self.facing is not None and normals is not None:
            inside &= np.asarray(normals) @ self.facing > FACING_COS
        return inside


def patch_axes(patch: np.ndarray, normal: np.ndarray | None) -> np.ndarray:
    """Box axes for a patch (M, 3): principal directions, the last one along ``normal`` if given."""
    centred = patch - patch.mean(axis=0)
    if normal is None and len(patch) < 3:
        axes = np.eye(3)
    elif normal is None:
        axes = np.linalg.svd(centred, full_matrices=False)[2]
    else:
        n = normal / max(np.linalg.norm(normal), 1e-12)
        tangent = centred - np.outer(centred @ n, n)
        _, _, vt = np.linalg.svd(tangent, full_matrices=False)
        t1 = vt[0] - (vt[0] @ n) * n
        t1 /= max(np.linalg.norm(t1), 1e-12)
        axes = np.stack([t1, np.cross(n, t1), n])
    if np.linalg.det(axes) < 0:
        axes = axes * np.array([[1.0], [1.0], [-1.0]])
    return axes


def jittered_box(seed: np.ndarray, axes: np.ndarray, half_sizes: np.ndarray, facing,
                 rng: np.random.Generator, center_jitter: float, size_jitter: float,
                 angle_jitter_deg: float) -> OrientedBox:
    """One user's version of a box: centre moved by N(0, center_jitter * half_size) per axis,
    sizes scaled by log-normal(size_jitter), axes rotated by a random angle ~ N(0, angle_jitter)."""
    rotvec = rng.normal(0.0, np.deg2rad(angle_jitter_deg), 3)
    rot = Rotation.from_rotvec(rotvec).as_matrix()
    new_axes = axes @ rot.T  # rotate each row
    sizes = half_sizes * np.exp(rng.normal(0.0, size_jitter, 3))
    center = seed + (rng.normal(0.0, center_jitter, 3) * half_sizes) @ axes
    face = None if facing is None else np.asarray(facing, float)
    return OrientedBox(center=center, axes=new_axes, half_sizes=sizes, facing=face)


def fit_hand_box(seed_idx: int, region: np.ndarray, points, normals, wrapped: bool,
                 hand_half: np.ndarray, rng, center_jitter, size_jitter, angle_jitter_deg,
                 margin: float = 0.005) -> OrientedBox:
    """A hand-sized box at points[seed_idx], oriented to the local patch of ``region`` (mask).

    The patch is the region's points within the largest hand half size of the seed. A surface
    patch gets the seed normal as depth axis, the hand's sizes and a facing test. A wrapped part
    gets PCA axes, a box around the patch (centred on it, sized to its extent + ``margin``, at
    most the hand's size) and no facing test, as a user frames a handle without the body.
    """
    seed = points[seed_idx]
    near = region & (np.linalg.norm(points - seed, axis=1) <= hand_half.max())
    patch = points[near] if near.sum() >= 3 else points[[seed_idx]]
    if not wrapped:
        axes = patch_axes(patch, normals[seed_idx])
        return jittered_box(seed, axes, hand_half, normals[seed_idx], rng, center_jitter,
                            size_jitter, angle_jitter_deg)
    axes = patch_axes(patch, None)
    local = (patch - patch.mean(axis=0)) @ axes.T  # (M, 3)
    lo, hi = local.min(axis=0), local.max(axis=0)
    center = patch.mean(axis=0) + (0.5 * (lo + hi)) @ axes
    half = np.minimum(np.sort(hand_half)[::-1], 0.5 * (hi - lo) + margin)
    return jittered_box(center, axes, half, None, rng, center_jitter, size_jitter, angle_jitter_deg)
