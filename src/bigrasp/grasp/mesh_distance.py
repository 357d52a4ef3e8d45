"""Exact signed distance to a triangle mesh, differentiable in the query (torch).

The grasp energy's contact and penetration terms need the distance to the object's real surface:
sparse surface samples are blind to thin parts (a 6 mm mug handle carries 12-44 of 512 samples, and
a fingertip passes through it between them). ``MeshDistance`` answers exactly:

- the closest point c(q) on the mesh is found without gradient: the triangles of the ``k`` surface
  samples nearest to q (a k-d tree over every face centroid plus area samples ``spacing`` apart)
  are tested exactly (Ericson, *Real-Time Collision Detection*, 5.1.5) and the nearest is kept;
- the sign comes from the angle-weighted pseudo-normal of the closest feature (face, edge or
  vertex; Baerentzen and Aanaes 2005), which is exact for a closed, consistently oriented mesh;
- the distance is then recomputed as s |q - c| from the gathered closest point, whose gradient in q
  is the exact gradient of the distance field, s (q - c) / |q - c|, almost everywhere.

The candidate search can miss the true closest triangle only where no sample of it lies among the
query's ``k`` nearest; the distance returned is then the exact distance to another triangle, at
most ``spacing`` farther (measured against ``trimesh.proximity.signed_distance`` in the tests).
"""
from __future__ import annotations

import numpy as np
import torch
import trimesh
from scipy.spatial import cKDTree

FACE, EDGE_AB, EDGE_BC, EDGE_CA, VERT_A, VERT_B, VERT_C = range(7)
NORMAL_BLEND = 0.002  # m: nearer the surface than this, a query's normal turns to the feature's pseudo-normal


def closest_on_triangles(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray]:
    """Closest points (P, 3) on triangles (a, b, c) (P, 3 each) to points p (P, 3), and the feature
    (P,) they lie on: ``FACE``, ``EDGE_AB``, ``EDGE_BC``, ``EDGE_CA``, ``VERT_A``, ``VERT_B``, ``VERT_C``."""
    ab, ac, ap, bp, cp = b - a, c - a, p - a, p - b, p - c
    dot = lambda u, v: np.einsum("ij,ij->i", u, v)  # noqa: E731
    d1, d2, d3, d4, d5, d6 = dot(ab, ap), dot(ac, ap), dot(ab, bp), dot(ac, bp), dot(ab, cp), dot(ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v, w = vb / denom, vc / denom
        out = a + ab * v[:, None] + ac * w[:, None]
        degenerate = ~np.isfinite(out).all(axis=1)      # a zero-area triangle: its nearest vertex below
        # Ericson's early returns: the first test that holds decides (VERT_A before VERT_B, ...);
        # each point is computed for its own rows only
        cases = [
            ((d1 <= 0) & (d2 <= 0), VERT_A, lambda m: a[m]),
            ((d3 >= 0) & (d4 <= d3), VERT_B, lambda m: b[m]),
            ((vc <= 0) & (d1 >= 0) & (d3 <= 0), EDGE_AB, lambda m: a[m] + ab[m] * (d1[m] / (d1[m] - d3[m]))[:, None]),
            ((d6 >= 0) & (d5 <= d6), VERT_C, lambda m: c[m]),
            ((vb <= 0) & (d2 >= 0) & (d6 <= 0), EDGE_CA, lambda m: a[m] + ac[m] * (d2[m] / (d2[m] - d6[m]))[:, None]),
            ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), EDGE_BC,
             lambda m: b[m] + (c[m] - b[m]) * ((d4[m] - d3[m]) / ((d4[m] - d3[m]) + (d5[m] - d6[m])))[:, None]),
        ]
        region = np.full(len(p), FACE)
        left = np.ones(len(p), dtype=bool)              # rows no earlier test has decided
        for mask, code, point in cases:
            m = np.flatnonzero(mask & left)
            if len(m):
                out[m] = point(m)
                region[m] = code
                left[m] = False
    if degenerate.any():
        corners = np.stack([a[degenerate], b[degenerate], c[degenerate]], 1)
        k = np.argmin(((corners - p[degenerate, None]) ** 2).sum(-1), axis=1)
        out[degenerate] = corners[np.arange(len(k)), k]
        region[degenerate] = np.array([VERT_A, VERT_B, VERT_C])[k]
    return out, region


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.clip(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12, None)


class MeshDistance:
    """Signed distance (positive outside) and outward normal of a triangle mesh at query points.

    ``mesh`` is a ``trimesh.Trimesh`` in the optimiser's frame and units (metres). ``spacing`` (m)
    sets the density of the candidate samples, ``k`` how many nearest samples' triangles are tested."""

    def __init__(self, mesh: trimesh.Trimesh, spacing: float = 0.0015, k: int = 4, seed: int = 0,
                 max_samples: int = 200_000) -> None:
        if len(mesh.faces) == 0:
            raise ValueError("the mesh has no faces")
        self.vertices = np.asarray(mesh.vertices, float)
        self.faces = np.asarray(mesh.faces, np.int64)
        self.tri = self.vertices[self.faces]                                   # (F, 3, 3)
        self._corners = tuple(np.ascontiguousarray(self.tri[:, i]) for i in range(3))   # a, b, c: (F, 3) each
        self.face_normals = _unit(np.asarray(mesh.face_normals, float))
        self.edge_normals, self.vertex_normals = self._pseudo_normals(mesh)
        n_area = int(min(max_samples, max(0.0, mesh.area) / spacing ** 2))
        pts, fid = [self.tri.mean(axis=1)], [np.arange(len(self.faces))]
        if n_area > 0:
            s, f = trimesh.sample.sample_surface(mesh, n_area, seed=seed)
            pts.append(np.asarray(s, float)), fid.append(np.asarray(f, np.int64))
        self.sample_face = np.concatenate(fid)
        self.tree = cKDTree(np.concatenate(pts))
        self.k = int(min(k, len(self.sample_face)))

    def _pseudo_normals(self, mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
        """Per face, its three edges' pseudo-normals (F, 3, 3) in the order AB, BC, CA (the sum of the
        adjacent faces' normals) and the angle-weighted pseudo-normal of every vertex (V, 3)."""
        fe = np.asarray(mesh.faces_unique_edges)                               # (F, 3): edges 01, 12, 20
        edge_sum = np.zeros((len(mesh.edges_unique), 3))
        np.add.at(edge_sum, fe.reshape(-1), np.repeat(self.face_normals, 3, axis=0))
        angles = np.nan_to_num(np.asarray(mesh.face_angles, float))           # (F, 3) at corners 0, 1, 2
        vert_sum = np.zeros((len(self.vertices), 3))
        np.add.at(vert_sum, self.faces.reshape(-1), (angles[..., None] * self.face_normals[:, None]).reshape(-1, 3))
        return _unit(edge_sum)[fe], _unit(vert_sum)

    def closest(self, query: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For points (P, 3): closest surface points (P, 3), signs (P,) (+1 outside) and the outward
        pseudo-normals (P, 3) of the features they lie on."""
        q = np.asarray(query, float).reshape(-1, 3)
        _, idx = self.tree.query(q, k=self.k)
        return self.closest_among(q, self.sample_face[np.asarray(idx).reshape(len(q), -1)])

    def signed(self, query: np.ndarray) -> np.ndarray:
        """Signed distances (P,) of points (P, 3), positive outside (no gradient)."""
        q = np.asarray(query, float).reshape(-1, 3)
        c, sign, _ = self.closest(q)
        return sign * np.linalg.norm(q - c, axis=1)

    def closest_among(self, q: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``closest`` with each query's candidate triangles given, ``faces`` (P, k). A face listed
        twice for one query is tested once (the first of equally near faces wins, as the first
        listing of a face comes before its repeats)."""
        P, k = faces.shape
        keep = np.ones((P, k), dtype=bool)
        for j in range(1, k):
            keep[:, j] = (faces[:, j:j + 1] != faces[:, :j]).all(axis=1)
        row, col = np.nonzero(keep)                                            # row-major: the listed order
        f = faces[row, col]
        qq = q[row]
        c, region = closest_on_triangles(qq, *(corner[f] for corner in self._corners))
        d2 = np.full((P, k), np.inf)
        d2[row, col] = ((c - qq) ** 2).sum(-1)
        best = np.argmin(d2, axis=1)
        rows = np.arange(P)
        at = (np.cumsum(keep.reshape(-1)) - 1).reshape(P, k)[rows, best]      # its place among the tested
        c, region, face = c[at], region[at], faces[rows, best]
        normal = self.face_normals[face].copy()
        for code, e in ((EDGE_AB, 0), (EDGE_BC, 1), (EDGE_CA, 2)):
            m = region == code
            normal[m] = self.edge_normals[face[m], e]
        for code, v in ((VERT_A, 0), (VERT_B, 1), (VERT_C, 2)):
            m = region == code
            normal[m] = self.vertex_normals[self.faces[face[m], v]]
        sign = np.where(((q - c) * normal).sum(-1) >= 0.0, 1.0, -1.0)
        return c, sign, normal

    def signed_distance(self, query: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Signed distances (...,) of query points (..., 3), differentiable in the query, and the
        outward normals (..., 3) at their closest points (constants)."""
        with torch.no_grad():
            c, sign, normal = self.closest(query.detach().reshape(-1, 3).double().numpy())
        as_t = lambda a: torch.as_tensor(a, dtype=query.dtype).reshape(*query.shape[:-1], *a.shape[1:])  # noqa: E731
        diff = query - as_t(c)
        dist = torch.sqrt((diff * diff).sum(-1) + 1e-12)
        return as_t(sign) * dist, as_t(normal)


class MeshSearch:
    """``MeshDistance`` for an optimiser's loop: each query's candidate triangles are looked up only
    when ``refresh`` is set (the loop sets it every few steps, as ``geometry.NearestSearch``); in
    between, the cached candidates are tested again exactly at the moved queries. Queries farther
    than ``band`` from every sample at the last lookup are *far*: ``signed_distance`` returns None
    for them (the caller keeps its sampled approximation there, where no contact or penetration
    term is active)."""

    def __init__(self, distance: MeshDistance, band: float = 0.02) -> None:
        self.distance, self.band = distance, float(band)
        self.refresh = True
        self._faces: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    def _lookup(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        md = self.distance
        d, idx = md.tree.query(q, k=md.k, distance_upper_bound=self.band)
        d, idx = np.asarray(d).reshape(len(q), -1), np.asarray(idx).reshape(len(q), -1)
        near = np.isfinite(d[:, 0])
        idx = np.where(np.isfinite(d), idx, idx[:, :1])          # fewer than k within the band: repeat the nearest
        return np.flatnonzero(near), md.sample_face[idx[near]]

    def signed_distance(self, key: str, query: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(near (P,) bool, signed distances of the near queries (P_near,), differentiable, and their
        outward normals (P_near, 3)) for query points (..., 3) flattened to P rows."""
        flat = query.reshape(-1, 3)
        q = flat.detach().double().numpy()
        cached = self._faces.get(key)
        if self.refresh or cached is None or cached[0].max(initial=-1) >= len(q):
            cached = self._lookup(q)
            self._faces[key] = cached
        rows, faces = cached
        near = torch.zeros(len(q), dtype=torch.bool)
        near[torch.as_tensor(rows, dtype=torch.long)] = True
        if len(rows) == 0:
            return near, flat.new_zeros(0), flat.new_zeros((0, 3))
        c, sign, normal = self.distance.closest_among(q[rows], faces)
        diff = flat[near] - torch.as_tensor(c, dtype=flat.dtype)
        dist = torch.sqrt((diff * diff).sum(-1) + 1e-12)
        sign_t = torch.as_tensor(sign, dtype=flat.dtype)
        # the outward normal as the distance field's gradient s (q - c) / |q - c|, differentiable in
        # q, blended into the closest feature's pseudo-normal within ``NORMAL_BLEND`` of the surface
        n = sign_t[:, None] * diff + NORMAL_BLEND * torch.as_tensor(normal, dtype=flat.dtype)
        n = n / torch.sqrt((n * n).sum(-1, keepdim=True) + 1e-12)
        return near, sign_t * dist, n
