"""Differentiable distance queries used by the grasp energy (torch).

The object is represented by sampled surface points with *outward* unit normals; the signed
distance comes from the tangent planes of the nearest samples (see ``signed_distance``).
Neighbour indices are found without gradient; distances are then recomputed from the gathered
samples, so their gradient w.r.t. the query is exact for the chosen samples.
"""
from __future__ import annotations

import numpy as np
import torch
from scipy.spatial import cKDTree


SD_NEIGHBOURS = 4  # tangent planes consulted by ``signed_distance``


def neighbour_table(points: np.ndarray, k: int = SD_NEIGHBOURS) -> torch.Tensor:
    """(N, k) indices of each sample's k nearest samples, itself first (a kNN graph on the surface)."""
    k = min(k, len(points))
    _, idx = cKDTree(points).query(points, k=k)
    return torch.as_tensor(np.asarray(idx).reshape(len(points), k), dtype=torch.long)


def gather_rows(table: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """``table[index]`` for an index tensor of any shape into the first dimension, by
    ``index_select`` (the same values; advanced indexing is several times slower on the CPU).
    Not for a ``table`` that needs a gradient (its backward differs in summation order)."""
    return table.index_select(0, index.reshape(-1)).reshape(*index.shape, *table.shape[1:])


def nearest_index(query: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """query (B, Q, 3), points (N, 3) -> (B, Q) index of the nearest point.

    A k-d tree (built per call: ~0.2 ms for the optimiser's 768 samples) instead of a dense
    (B, Q, N) cdist + argmin: measured 4x faster for 128 poses x 110 queries, same indices."""
    with torch.no_grad():
        flat = query.detach().reshape(-1, 3).double().numpy()
        _, idx = cKDTree(points.detach().double().numpy()).query(flat)
        return torch.as_tensor(np.asarray(idx), dtype=torch.long).reshape(query.shape[:2])


class NearestSearch:
    """Nearest-sample indices that avoid a full search on most optimiser steps.

    A full search runs when ``refresh`` is set (the optimiser sets it every few steps); otherwise
    the nearest is re-picked among the kNN-graph neighbours of the previous nearest sample, a
    greedy walk of one hop per step that follows a pose moving a little per step."""

    def __init__(self) -> None:
        self.refresh, self._last, self._mesh = True, {}, {}

    def exact(self, key: str, query: torch.Tensor, distance, band: float):
        """``MeshSearch.signed_distance`` of ``distance`` (a ``MeshDistance``) for ``query``, its
        candidate triangles looked up on the same steps as the nearest samples."""
        from bigrasp.grasp.mesh_distance import MeshSearch

        ms = self._mesh.get(id(distance))
        if ms is None:
            ms = self._mesh[id(distance)] = MeshSearch(distance, band)
        ms.refresh = self.refresh
        return ms.signed_distance(key, query)

    def __call__(self, key: str, query: torch.Tensor, points: torch.Tensor, table: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            last = self._last.get(key)
            if self.refresh or last is None or last.shape != query.shape[:2]:
                last = nearest_index(query, points)
            else:
                hood = gather_rows(table, last)                                        # (B, Q, k)
                d = ((gather_rows(points, hood) - query[:, :, None]) ** 2).sum(-1)
                last = torch.gather(hood, 2, d.argmin(dim=-1, keepdim=True))[..., 0]
            self._last[key] = last
            return last


def signed_distance(query: torch.Tensor, points: torch.Tensor, normals: torch.Tensor,
                    table: torch.Tensor, nearest: torch.Tensor | None = None) -> torch.Tensor:
    """Approximate signed distance (B, Q) to the sampled surface; positive outside.

    The largest tangent-plane distance max_j (q - p_j) . n_j over the nearest sample and its
    kNN-graph neighbours (``table``, (N, k)): exact on flat faces, never calls a point just outside
    a convex edge "inside" (a single nearest sample on the adjacent face would), slightly
    conservative (larger penetration) within a radius of convex edges. ``nearest`` (B, Q)
    optionally gives the nearest indices.

    With gradients, the largest plane is picked without them and only its distance is computed
    again with them: the same value (the same operations on the same numbers) and the same
    gradient (the max passes it to that plane alone) from a graph a k-th the size."""
    nearest = nearest_index(query, points) if nearest is None else nearest
    idx = gather_rows(table, nearest)                                                    # (B, Q, k)
    if not (torch.is_grad_enabled() and query.requires_grad):
        return ((query[:, :, None] - gather_rows(points, idx)) * gather_rows(normals, idx)).sum(-1).max(dim=-1).values
    with torch.no_grad():
        along = ((query[:, :, None] - gather_rows(points, idx)) * gather_rows(normals, idx)).sum(-1)
        best = torch.gather(idx, 2, along.max(dim=-1).indices[..., None])[..., 0]   # (B, Q)
    return ((query - gather_rows(points, best)) * gather_rows(normals, best)).sum(-1)


def segment_distance(a0: torch.Tensor, a1: torch.Tensor, b0: torch.Tensor, b1: torch.Tensor) -> torch.Tensor:
    """Closest distance between segments a0-a1 and b0-b1 (broadcast over leading dims, last dim 3).

    Ericson, Real-Time Collision Detection, Sec. 5.1.9, with clamping; parallel segments fall back
    to the end-point projection. Differentiable almost everywhere."""
    d1, d2, r = a1 - a0, b1 - b0, a0 - b0
    a, e = (d1 * d1).sum(-1), (d2 * d2).sum(-1)
    f, c, b = (d2 * r).sum(-1), (d1 * r).sum(-1), (d1 * d2).sum(-1)
    denom = (a * e - b * b).clamp_min(1e-12)
    s = ((b * f - c * e) / denom).clamp(0.0, 1.0)
    t = (b * s + f) / e.clamp_min(1e-12)
    t_c = t.clamp(0.0, 1.0)
    s = torch.where((t < 0) | (t > 1), ((b * t_c - c) / a.clamp_min(1e-12)).clamp(0.0, 1.0), s)
    diff = (a0 + s[..., None] * d1) - (b0 + t_c[..., None] * d2)
    return torch.sqrt((diff * diff).sum(-1) + 1e-12)


def segment_points(p0: torch.Tensor, p1: torch.Tensor, n: int) -> torch.Tensor:
    """(B, C, 3) segments -> (B, C * n, 3) evenly spaced points including both ends."""
    w = torch.linspace(0.0, 1.0, n, dtype=p0.dtype)[None, None, :, None]     # (1, 1, n, 1)
    pts = p0[:, :, None] * (1 - w) + p1[:, :, None] * w                      # (B, C, n, 3)
    return pts.reshape(p0.shape[0], -1, 3)
