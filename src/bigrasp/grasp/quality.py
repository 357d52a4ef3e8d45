"""Generalised Ferrari–Canny grasp quality Q1 over the contacts of both hands (paper Sec. 4.3/4.4).

The paper scores bimanual grasps with "the generalized Q1 analytic measure" of Liu et al. (2020,
Deep Differentiable Grasp Planner), i.e. the Ferrari–Canny L1 metric: the radius of the largest
origin-centred ball inside the convex hull of the primitive contact wrenches.

Interpretations chosen where the paper is silent:
- Coulomb friction cones are linearised with ``n_edges`` edges; each edge force has a *unit normal
  component*: f = n + mu (cos t * t1 + sin t * t2) (GraspIt!/DexGraspNet convention).
- Wrenches are (f, (p - c) x f / rho) with rho the torque scale: by default the largest distance of
  a contact from the centre ``c`` (pass the object's radius as ``torque_scale`` to normalise by
  the object's size instead).
- Contacts of both hands are pooled: the bimanual grasp is one multi-contact grasp.
- Q1 = min facet distance from the origin if the origin is strictly inside the 6D hull, else 0; a
  wrench set that does not span 6D (e.g. two point contacts cannot resist torsion about their axis)
  or any Qhull failure gives 0.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from bigrasp.errors import InputError


@dataclass
class Q1Config:
    mu: float = 0.5                  # Coulomb friction coefficient
    n_edges: int = 8                 # edges of the linearised friction cone
    torque_scale: float | None = None  # rho; None = max contact distance from the centre
    inside_tol: float = 1e-9         # origin must be farther than this from every facet

    def validate(self) -> None:
        if not self.mu > 0 or self.n_edges < 3 or not self.inside_tol >= 0:
            raise ValueError(f"grasp.study.q1 needs mu > 0, n_edges >= 3 and inside_tol >= 0, got {self.mu}, "
                             f"{self.n_edges} and {self.inside_tol}")
        if self.torque_scale is not None and not self.torque_scale > 0:
            raise ValueError(f"grasp.study.q1.torque_scale must be > 0 or null, got {self.torque_scale}")


def _check_contacts(points: np.ndarray, normals: np.ndarray, center: np.ndarray):
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3) if np.size(points) else np.zeros((0, 3))
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 3) if np.size(normals) else np.zeros((0, 3))
    c = np.asarray(center, dtype=np.float64).reshape(-1)
    if p.shape != n.shape:
        raise InputError("q1", f"points {p.shape} and normals {n.shape} differ in shape")
    if c.shape != (3,):
        raise InputError("q1", f"center must have 3 coordinates, got {c.shape}")
    if not (np.isfinite(p).all() and np.isfinite(n).all() and np.isfinite(c).all()):
        raise InputError("q1", "non-finite contact points, normals or centre")
    norm = np.linalg.norm(n, axis=1, keepdims=True)  # (k, 1)
    if (norm < 1e-12).any():
        raise InputError("q1", "zero-length contact normal")
    return p, n / norm, c


def tangent_basis(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents (k, 3) each, orthonormal to the unit ``normals`` (k, 3)."""
    helper = np.where(np.abs(normals[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])  # (k, 3)
    t1 = np.cross(normals, helper)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(normals, t1)
    return t1, t2


def friction_cone_edges(normals: np.ndarray, mu: float, n_edges: int) -> np.ndarray:
    """Edge forces (k, n_edges, 3) of the linearised cones around unit inward ``normals`` (k, 3)."""
    if n_edges < 3:
        raise InputError("q1", f"n_edges must be >= 3, got {n_edges}")
    t1, t2 = tangent_basis(normals)
    ang = 2.0 * np.pi * np.arange(n_edges) / n_edges                          # (E,)
    tang = np.cos(ang)[None, :, None] * t1[:, None] + np.sin(ang)[None, :, None] * t2[:, None]
    return normals[:, None, :] + mu * tang                                    # (k, E, 3)


def contact_wrenches(points, normals, center, *, mu: float = 0.5, n_edges: int = 8,
                     torque_scale: float | None = None) -> np.ndarray:
    """Primitive wrenches (k * n_edges, 6) = (f, (p - c) x f / rho) of all friction-cone edges."""
    p, n, c = _check_contacts(points, normals, center)
    if len(p) == 0:
        return np.zeros((0, 6))
    arm = p - c                                                               # (k, 3)
    rho = float(torque_scale) if torque_scale is not None else float(np.linalg.norm(arm, axis=1).max())
    if not rho > 0:
        raise InputError("q1", f"torque scale must be positive, got {rho}")
    f = friction_cone_edges(n, mu, n_edges)                                   # (k, E, 3)
    tau = np.cross(np.broadcast_to(arm[:, None, :], f.shape), f) / rho        # (k, E, 3)
    return np.concatenate([f, tau], axis=-1).reshape(-1, 6)


def q1_from_wrenches(wrenches: np.ndarray, inside_tol: float = 1e-9) -> float:
    """Ferrari–Canny Q1 of a wrench set (m, d) in any dimension d: the smallest distance from the
    origin to a facet of the convex hull if the origin is strictly inside, else 0."""
    w = np.asarray(wrenches, dtype=np.float64)
    if w.ndim != 2 or len(w) <= w.shape[1] or np.linalg.matrix_rank(w, tol=1e-9) < w.shape[1]:
        return 0.0  # cannot span d dimensions: no interior, no force closure
    try:
        hull = ConvexHull(w)
    except (QhullError, ValueError):
        return 0.0
    dist = -hull.equations[:, -1]  # facet normals are unit and point outwards: n.x + b <= 0 inside
    dmin = float(dist.min())
    return dmin if dmin > inside_tol else 0.0


def q1(points, normals, center, *, mu: float = 0.5, n_edges: int = 8,
       torque_scale: float | None = None) -> float:
    """Generalised Q1 of contacts ``points`` (k, 3) with inward ``normals`` (k, 3) about ``center`` (3,)."""
    w = contact_wrenches(points, normals, center, mu=mu, n_edges=n_edges, torque_scale=torque_scale)
    return q1_from_wrenches(w)


def q1_with_config(points, normals, center, cfg: Q1Config) -> float:
    """:func:`q1` with its parameters taken from a :class:`Q1Config`."""
    w = contact_wrenches(points, normals, center, mu=cfg.mu, n_edges=cfg.n_edges,
                         torque_scale=cfg.torque_scale)
    return q1_from_wrenches(w, inside_tol=cfg.inside_tol)


def planar_contact_wrenches(points, normals, center, *, mu: float = 0.5,
                            torque_scale: float | None = None) -> np.ndarray:
    """Planar analogue (2k, 3) = (fx, fy, tau_z / rho) with the two friction-cone edges n ± mu t.

    Useful for 2D analyses (and analytic checks); feed it to :func:`q1_from_wrenches`."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    n = np.asarray(normals, dtype=np.float64).reshape(-1, 2)
    if p.shape != n.shape:
        raise InputError("q1", f"points {p.shape} and normals {n.shape} differ in shape")
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    t = np.stack([-n[:, 1], n[:, 0]], axis=1)                                 # (k, 2)
    f = np.stack([n + mu * t, n - mu * t], axis=1)                            # (k, 2, 2)
    arm = p - np.asarray(center, dtype=np.float64).reshape(1, 2)              # (k, 2)
    rho = float(torque_scale) if torque_scale is not None else float(np.linalg.norm(arm, axis=1).max())
    tau = (arm[:, None, 0] * f[..., 1] - arm[:, None, 1] * f[..., 0]) / rho   # (k, 2)
    return np.concatenate([f, tau[..., None]], axis=-1).reshape(-1, 3)
