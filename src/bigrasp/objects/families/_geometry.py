"""Labelled solid primitives for the object families: revolved profiles, swept tubes, boxes, cylinders.

Every builder returns a :class:`Piece`: a closed, outward-oriented ``trimesh.Trimesh`` plus one part id
per face, so that :func:`bigrasp.objects.families._assemble.assemble` can carry labels through the union.
All lengths are metres, z up.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from bigrasp.objects.parts import PART_ID


@dataclass
class Piece:
    """One solid building block with a part id per face."""

    mesh: trimesh.Trimesh
    labels: np.ndarray  # (F,) int part ids


def _oriented(vertices: np.ndarray, faces: np.ndarray) -> trimesh.Trimesh:
    """Build a mesh and flip its winding if the enclosed volume came out negative."""
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=True, validate=False)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def labelled(mesh: trimesh.Trimesh, part: str) -> Piece:
    """Wrap a closed primitive so that all its faces carry one part label."""
    if mesh.volume < 0:
        mesh.invert()
    return Piece(mesh, np.full(len(mesh.faces), PART_ID[part], dtype=np.int64))


def revolve_profile(profile: np.ndarray, segment_parts: list[str], sections: int = 48) -> Piece:
    """Revolve a (radius, z) polyline about the z axis into a closed solid.

    The profile must start and end on the axis (radius 0), which become single pole vertices;
    segment ``i`` (between profile points ``i`` and ``i+1``) gives all its faces ``segment_parts[i]``.
    """
    prof = np.asarray(profile, dtype=np.float64)  # (n, 2)
    n = len(prof)
    if len(segment_parts) != n - 1 or prof[0, 0] != 0.0 or prof[-1, 0] != 0.0:
        raise ValueError("profile must run axis-to-axis with one part per segment")
    theta = np.linspace(0.0, 2 * np.pi, sections, endpoint=False)
    ring = np.stack([np.cos(theta), np.sin(theta)], axis=1)  # (S, 2)
    inner = prof[1:-1]  # (n-2, 2)
    verts = np.concatenate([
        [[0.0, 0.0, prof[0, 1]]],
        np.concatenate([inner[:, None, 0:1] * ring[None], np.repeat(inner[:, None, 1:2], sections, 1)], axis=2)
        .reshape(-1, 3),
        [[0.0, 0.0, prof[-1, 1]]],
    ])
    top = len(verts) - 1

    def vid(i: int, j: np.ndarray) -> np.ndarray:
        return 1 + (i - 1) * sections + (j % sections)

    j = np.arange(sections)
    faces, labels = [], []
    for i in range(n - 1):
        if i == 0:
            f = np.stack([np.zeros_like(j), vid(1, j + 1), vid(1, j)], axis=1)
        elif i == n - 2:
            f = np.stack([vid(i, j), vid(i, j + 1), np.full_like(j, top)], axis=1)
        else:
            a, b, c, d = vid(i, j), vid(i, j + 1), vid(i + 1, j + 1), vid(i + 1, j)
            f = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
        faces.append(f)
        labels.append(np.full(len(f), PART_ID[segment_parts[i]]))
    faces = np.concatenate(faces)
    mesh = trimesh.Trimesh(vertices=verts, faces=faces, process=False, validate=False)
    if mesh.volume < 0:
        mesh.invert()
    return Piece(mesh, np.concatenate(labels).astype(np.int64))


def _frames(path: np.ndarray, ref: np.ndarray, closed: bool) -> tuple[np.ndarray, np.ndarray]:
    """Per-point unit vectors (u, v) spanning the plane normal to the path tangent; u follows ``ref``."""
    if closed:
        tang = np.roll(path, -1, 0) - np.roll(path, 1, 0)
    else:
        tang = np.gradient(path, axis=0)
    tang /= np.linalg.norm(tang, axis=1, keepdims=True)
    u = ref[None, :] - (tang @ ref)[:, None] * tang  # (n, 3)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(tang, u)
    return u, v


def tube(path: np.ndarray, half_u, half_v, part: str, ref=(0.0, 0.0, 1.0),
         closed: bool = False, sections: int = 20) -> Piece:
    """Sweep an ellipse (half-axes ``half_u`` along ``ref``, ``half_v`` across) along a 3-D path.

    ``half_u``/``half_v`` may be scalars or per-point arrays (tapering). Open paths get flat end caps;
    ``closed`` paths (rings) join their last point to the first. ``ref`` must never be parallel to
    the path tangent (use the normal of a planar path).
    """
    path = np.asarray(path, dtype=np.float64)  # (n, 3)
    n = len(path)
    hu = np.broadcast_to(np.asarray(half_u, dtype=np.float64), (n,))
    hv = np.broadcast_to(np.asarray(half_v, dtype=np.float64), (n,))
    u, v = _frames(path, np.asarray(ref, dtype=np.float64), closed)
    ang = np.linspace(0.0, 2 * np.pi, sections, endpoint=False)
    ring = (path[:, None, :] + (hu[:, None] * np.cos(ang))[..., None] * u[:, None, :]
            + (hv[:, None] * np.sin(ang))[..., None] * v[:, None, :])  # (n, S, 3)
    verts = ring.reshape(-1, 3)
    j = np.arange(sections)
    rows = n if closed else n - 1
    faces = []
    for i in range(rows):
        i2 = (i + 1) % n
        a, b = i * sections + j, i * sections + (j + 1) % sections
        c, d = i2 * sections + (j + 1) % sections, i2 * sections + j
        faces += [np.stack([a, b, c], 1), np.stack([a, c, d], 1)]
    if not closed:
        verts = np.concatenate([verts, path[[0, -1]]])
        c0, c1 = len(verts) - 2, len(verts) - 1
        last = (n - 1) * sections
        faces += [np.stack([np.full_like(j, c0), (j + 1) % sections, j], 1),
                  np.stack([np.full_like(j, c1), last + j, last + (j + 1) % sections], 1)]
    mesh = _oriented(verts, np.concatenate(faces))
    return labelled(mesh, part)


def box(extents, part: str, center=(0.0, 0.0, 0.0), transform: np.ndarray | None = None) -> Piece:
    """An axis-aligned box (then optionally transformed) carrying one part label."""
    mesh = trimesh.creation.box(extents=extents)
    mesh.apply_translation(center)
    if transform is not None:
        mesh.apply_transform(transform)
    return labelled(mesh, part)


def cylinder(radius: float, height: float, part: str, center=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 1.0),
             sections: int = 32) -> Piece:
    """A cylinder of given radius/height centred at ``center`` along ``axis``."""
    mesh = trimesh.creation.cylinder(radius=radius, height=height, sections=sections)
    mesh.apply_transform(trimesh.geometry.align_vectors([0, 0, 1], axis))
    mesh.apply_translation(center)
    return labelled(mesh, part)


def sphere(radius: float, part: str, center=(0.0, 0.0, 0.0), subdivisions: int = 2) -> Piece:
    """An icosphere carrying one part label."""
    mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    mesh.apply_translation(center)
    return labelled(mesh, part)


def torus(major: float, minor: float, part: str, transform: np.ndarray | None = None,
          sections: int = 40, minor_sections: int = 14) -> Piece:
    """A torus in the xy plane (then transformed) carrying one part label."""
    mesh = trimesh.creation.torus(major_radius=major, minor_radius=minor,
                                  major_sections=sections, minor_sections=minor_sections)
    if transform is not None:
        mesh.apply_transform(transform)
    return labelled(mesh, part)


def transformed(piece: Piece, matrix: np.ndarray) -> Piece:
    """A copy of ``piece`` moved by a 4x4 rigid transform (labels unchanged)."""
    mesh = piece.mesh.copy()
    mesh.apply_transform(matrix)
    return Piece(mesh, piece.labels.copy())
