"""Small analytic point-sampled objects, one per category, with part ids.

They let the annotation simulators be exercised and reported on without the mesh generator:
surfaces are sampled uniformly by area from primitives (tubes, disks/annuli, torus arcs), in
metres, z up. ``toy_object(category, n, rng)`` returns a ``ToyObject``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bigrasp.errors import InputError
from bigrasp.objects.parts import PART_ID


@dataclass
class ToyObject:
    points: np.ndarray    # (N, 3) metres
    normals: np.ndarray   # (N, 3) unit outward
    part_ids: np.ndarray  # (N,) int64
    category: str
    center: np.ndarray    # (3,) centre of mass used by the annotators


def _frame(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors orthogonal to ``axis`` (and each other)."""
    a = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0, 0]) if abs(a[0]) < 0.9 else np.array([0, 1.0, 0])
    u = np.cross(a, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(a, u)


def tube(p0, p1, r, inward=False):
    """Open cylinder side from p0 to p1: (area, sampler(n, rng) -> (points, normals))."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    axis = p1 - p0
    u, v = _frame(axis)

    def sample(n, rng):
        t, phi = rng.random(n), rng.random(n) * 2 * np.pi
        radial = np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v  # (n, 3)
        return p0 + t[:, None] * axis + r * radial, -radial if inward else radial
    return 2 * np.pi * r * np.linalg.norm(axis), sample


def annulus(c, normal, r_in, r_out):
    """Flat ring (a disk when r_in = 0) centred at c facing ``normal``."""
    c, normal = np.asarray(c, float), np.asarray(normal, float) / np.linalg.norm(normal)
    u, v = _frame(normal)

    def sample(n, rng):
        rad = np.sqrt(rng.uniform(r_in ** 2, r_out ** 2, n))
        phi = rng.random(n) * 2 * np.pi
        pts = c + rad[:, None] * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v)
        return pts, np.repeat(normal[None], n, 0)
    return np.pi * (r_out ** 2 - r_in ** 2), sample


def torus_arc(c, e1, e2, big_r, r, a0, a1):
    """Torus tube of radius r around the arc c + big_r (cos a e1 + sin a e2), a in [a0, a1]."""
    c, e1, e2 = (np.asarray(x, float) for x in (c, e1, e2))
    e3 = np.cross(e1, e2)

    def sample(n, rng):
        a, phi = rng.uniform(a0, a1, n), rng.random(n) * 2 * np.pi
        out = np.cos(a)[:, None] * e1 + np.sin(a)[:, None] * e2  # (n, 3) in-plane radial
        nrm = np.cos(phi)[:, None] * out + np.sin(phi)[:, None] * e3
        return c + big_r * out + r * nrm, nrm
    return (a1 - a0) * big_r * 2 * np.pi * r, sample


def _assemble(pieces, n, rng, category, center=None) -> ToyObject:
    """Sample n points over (part name, primitive) pieces proportionally to area."""
    areas = np.array([prim[0] for _, prim in pieces])
    counts = rng.multinomial(n, areas / areas.sum())
    pts, nrm, ids = [], [], []
    for (part, (_, sample)), k in zip(pieces, counts):
        p, q = sample(int(k), rng)
        pts.append(p), nrm.append(q), ids.append(np.full(int(k), PART_ID[part]))
    points = np.concatenate(pts)
    c = points.mean(axis=0) if center is None else np.asarray(center, float)
    return ToyObject(points, np.concatenate(nrm), np.concatenate(ids).astype(np.int64), category, c)


X, Y, Z = np.eye(3)


def _cup(r, h, wall=0.004, rim=True):
    """Body side (outer and inner wall), base and rim of an open cup of radius r, height h."""
    out = [("body", tube([0, 0, 0], [0, 0, h], r)), ("base", annulus([0, 0, 0], -Z, 0, r)),
           ("body", tube([0, 0, wall], [0, 0, h], r - wall, inward=True)),
           ("body", annulus([0, 0, wall], Z, 0, r - wall))]
    return out + ([("rim", annulus([0, 0, h], Z, r - wall, r))] if rim else [])


def _pieces(category: str):
    if category == "mug":
        return _cup(0.04, 0.10) + [("handle", torus_arc([0.042, 0, 0.05], X, Z, 0.03, 0.007, -1.4, 1.4))]
    if category in ("pan", "pot"):
        r, h, length = (0.12, 0.05, 0.20) if category == "pan" else (0.09, 0.12, 0.17)
        return _cup(r, h) + [("handle", tube([r, 0, h * 0.8], [r + length, 0, h * 0.8 + 0.02], 0.012))]
    if category == "kitchen_pot":
        loops = [("handle", torus_arc([s * 0.12, 0, 0.15], s * X, Y, 0.03, 0.008, -1.4, 1.4)) for s in (1, -1)]
        return _cup(0.12, 0.18) + loops + [("lid", annulus([0, 0, 0.18], Z, 0, 0.116))]
    if category == "kettle":
        return [("body", tube([0, 0, 0], [0, 0, 0.18], 0.08)), ("base", annulus([0, 0, 0], -Z, 0, 0.08)),
                ("lid", annulus([0, 0, 0.18], Z, 0, 0.08)),
                ("handle", torus_arc([0.08, 0, 0.11], X, Z, 0.055, 0.01, -1.3, 1.3)),
                ("spout", tube([-0.07, 0, 0.05], [-0.15, 0, 0.15], 0.012))]
    if category == "tool":
        return [("handle", tube([0.03, 0, 0.015], [0.28, 0, 0.015], 0.014)),
                ("head", tube([0, -0.06, 0.015], [0, 0.06, 0.015], 0.02))]
    if category == "vase":
        return [("body", tube([0, 0, 0.0], [0, 0, 0.2], 0.08)), ("base", annulus([0, 0, 0], -Z, 0, 0.08)),
                ("body", annulus([0, 0, 0.2], Z, 0.03, 0.08)), ("neck", tube([0, 0, 0.2], [0, 0, 0.3], 0.03)),
                ("rim", annulus([0, 0, 0.3], Z, 0.025, 0.03))]
    if category == "cad":
        return [("body", tube([0, 0, 0], [0, 0, 0.1], 0.05)), ("body", annulus([0, 0, 0.1], Z, 0, 0.05)),
                ("base", annulus([0, 0, 0], -Z, 0, 0.05)),
                ("flange", tube([0.05, 0, 0.05], [0.14, 0, 0.05], 0.015)),
                ("flange", tube([-0.05, 0, 0.05], [-0.14, 0, 0.05], 0.015))]
    raise InputError("category", f"no toy object for {category!r}")


def toy_object(category: str, n: int = 2000, rng: np.random.Generator | None = None) -> ToyObject:
    """A toy object of ``category`` with n surface points; the tool's centre sits near its head."""
    rng = np.random.default_rng(0) if rng is None else rng
    center = np.array([0.06, 0.0, 0.015]) if category == "tool" else None
    return _assemble(_pieces(category), n, rng, category, center)
