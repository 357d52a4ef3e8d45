"""Even (blue-noise) surface sampling: the point set P of the paper (Sec. 3, 5000 points).

``sample_surface`` draws ``oversample * N`` points uniformly by area and thins them to exactly
N with weighted sample elimination (Yuksel 2015, "Sample Elimination for Generating Poisson
Disk Sample Sets", Eq. 1-2 with alpha = 8 and the weight limiting of Sec. 3.3). Yuksel removes
one sample at a time from a heap; here every round removes, at once, all samples whose weight
is the strict maximum of their still-alive neighbourhood (they are mutually non-adjacent, so a
round equals a sequence of single removals up to the order inside it). This keeps the method
vectorised (numpy + scipy) and fast: ~0.3 s for N = 5000 on one core.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from bigrasp.objects.parts import UNKNOWN_PART

WSE_ALPHA = 8.0
WSE_BETA = 0.65
WSE_GAMMA = 1.5


@dataclass
class SurfaceSample:
    """Points on a mesh surface with their outward normals, part ids and source faces."""

    points: np.ndarray  # (N, 3) float64
    normals: np.ndarray  # (N, 3) unit, the source face's normal
    part_ids: np.ndarray  # (N,) int64, UNKNOWN_PART (-1) where the mesh has no labels
    face_index: np.ndarray  # (N,) int64 index into mesh.faces


def sample_uniform_surface(mesh: trimesh.Trimesh, n: int, rng: np.random.Generator
                           ) -> tuple[np.ndarray, np.ndarray]:
    """Uniform-by-area random points: returns points (n, 3) and their face indices (n,)."""
    cdf = np.cumsum(mesh.area_faces)  # (F,)
    faces = np.searchsorted(cdf, rng.random(n) * cdf[-1], side="right")
    faces = np.minimum(faces, len(cdf) - 1)
    uv = rng.random((n, 2))
    outside = uv.sum(axis=1) > 1.0
    uv[outside] = 1.0 - uv[outside]  # reflect into the triangle: stays uniform
    tri = mesh.triangles[faces]  # (n, 3, 3)
    points = tri[:, 0] + uv[:, :1] * (tri[:, 1] - tri[:, 0]) + uv[:, 1:] * (tri[:, 2] - tri[:, 0])
    return points, faces.astype(np.int64)


def sample_surface(mesh: trimesh.Trimesh, n_points: int = 5000, *, seed: int = 0,
                   face_parts: np.ndarray | None = None, oversample: int = 5) -> SurfaceSample:
    """Exactly ``n_points`` evenly spread surface points with unit normals and part ids.

    Normals are the source faces' normals, so they are as outward as the mesh's winding;
    ``repair_mesh`` makes that consistent and outward, also for open scans.
    """
    if n_points < 1:
        raise ValueError(f"n_points must be >= 1, got {n_points}")
    if face_parts is not None and len(face_parts) != len(mesh.faces):
        raise ValueError(f"face_parts has {len(face_parts)} entries for {len(mesh.faces)} faces")
    rng = np.random.default_rng(seed)
    candidates, faces = sample_uniform_surface(mesh, max(oversample, 1) * n_points, rng)
    keep = weighted_sample_elimination(candidates, n_points, float(mesh.area), rng)
    faces = faces[keep]
    normals = np.asarray(mesh.face_normals)[faces]
    normals = normals / np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    if face_parts is None:
        part_ids = np.full(n_points, UNKNOWN_PART, dtype=np.int64)
    else:
        part_ids = np.asarray(face_parts, dtype=np.int64)[faces]
    return SurfaceSample(candidates[keep], normals, part_ids, faces)


def _wse_pairs(points: np.ndarray, r_max: float, r_min: float
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pairs (i, j) closer than 2 r_max and w_ij = (1 - d_hat/(2 r_max))^alpha (Yuksel Eq. 1-2)."""
    pairs = cKDTree(points).query_pairs(2.0 * r_max, output_type="ndarray")  # (P, 2)
    a, b = pairs[:, 0], pairs[:, 1]
    d = np.linalg.norm(points[a] - points[b], axis=1)  # (P,)
    w = (1.0 - np.maximum(d, r_min) / (2.0 * r_max)) ** WSE_ALPHA
    return a, b, w


def weighted_sample_elimination(points: np.ndarray, n: int, area: float,
                                rng: np.random.Generator) -> np.ndarray:
    """Indices (n,) of the samples kept by Yuksel's weighted sample elimination on a surface.

    r_max = sqrt(A / (2 sqrt(3) N)) is the largest Poisson-disk radius N samples can have on
    area A (Yuksel Eq. 5, 2-D); weights are limited below r_min (Sec. 3.3). Each round removes
    every alive sample whose weight beats all of its alive neighbours' (ties broken at random),
    at most as many as are still in excess, highest weight first.
    """
    m = len(points)
    if n >= m:
        return np.arange(m)
    r_max = np.sqrt(area / (2.0 * np.sqrt(3.0) * n))
    r_min = r_max * (1.0 - (n / m) ** WSE_GAMMA) * WSE_BETA
    a, b, w = _wse_pairs(points, r_max, r_min)  # (P,), (P,), (P,)
    alive = np.ones(m, dtype=bool)
    tiebreak = rng.permutation(m)  # (M,) random order among equal weights
    while (excess := int(alive.sum()) - n) > 0:
        if len(a) == 0:  # no two samples overlap any more: drop at random
            alive[rng.choice(np.flatnonzero(alive), size=excess, replace=False)] = False
            break
        weight = np.bincount(a, w, minlength=m) + np.bincount(b, w, minlength=m)  # (M,)
        removed = _local_maxima(a, b, weight, tiebreak, alive, excess)
        alive[removed] = False
        still = alive[a] & alive[b]
        a, b, w = a[still], b[still], w[still]
    return np.flatnonzero(alive)


def _local_maxima(a: np.ndarray, b: np.ndarray, key: np.ndarray, tiebreak: np.ndarray,
                  alive: np.ndarray, excess: int) -> np.ndarray:
    """Samples with an edge whose key beats every neighbour's; at most ``excess``, best first."""
    ka, kb = key[a], key[b]
    a_lower = (ka < kb) | ((ka == kb) & (tiebreak[a] < tiebreak[b]))
    losers = np.where(a_lower, a, b)  # (P,) the lower end of every edge
    lost = np.bincount(losers, minlength=len(key)) > 0
    has_edge = np.zeros(len(key), dtype=bool)
    has_edge[a] = True
    has_edge[b] = True
    winners = np.flatnonzero(alive & has_edge & ~lost)
    if len(winners) > excess:
        winners = winners[np.lexsort((-tiebreak[winners], -key[winners]))[:excess]]
    return winners


def mean_nearest_neighbour_distance(points: np.ndarray) -> float:
    """Mean distance from each point to its nearest other point."""
    d, _ = cKDTree(points).query(points, k=2)
    return float(d[:, 1].mean())


def min_distance_ratio(points: np.ndarray, mesh: trimesh.Trimesh, seed: int = 0) -> float:
    """Mean nearest-neighbour spacing of ``points`` over that of as many uniform random points.

    About 1 for a random set; an even blue-noise set on a smooth surface gives ~1.5-1.7.
    """
    rng = np.random.default_rng(seed + 7919)
    uniform, _ = sample_uniform_surface(mesh, len(points), rng)
    return mean_nearest_neighbour_distance(points) / mean_nearest_neighbour_distance(uniform)
