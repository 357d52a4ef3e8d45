"""Union labelled pieces into one watertight solid and carry the per-face part ids through it.

Label transfer method (exact, not geometric): every piece enters manifold3d as its own *original*
mesh, under an id reserved with ``Manifold.reserve_ids`` and with ``face_id`` = its triangle indices
(``as_original`` is avoided: it re-numbers ``face_id`` by coplanar groups). After the boolean,
manifold3d reports for each output triangle the original mesh it came from (``run_original_id``
over ``run_index`` ranges) and the index of the source triangle inside that mesh (``face_id``). An output face therefore inherits the label of the
input face it is a piece of. Faces of subtracted pieces (hole walls) take the subtracted piece's
labels. If provenance is ever missing (it is not for manifold3d >= 3), we fall back to the label of
the nearest input face centroid (a KD-tree over all input face centroids).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import manifold3d as m3
import numpy as np
import trimesh
from scipy.spatial import cKDTree

from bigrasp.objects.families._geometry import Piece


@dataclass
class FamilyResult:
    """What a family function returns: a labelled watertight solid and its sampled parameters."""

    mesh: trimesh.Trimesh
    face_parts: np.ndarray  # (F,) int
    params: dict = field(default_factory=dict)


def _to_manifold(piece: Piece) -> tuple[m3.Manifold, int]:
    """The piece as a manifold3d solid tagged with a fresh original id and per-triangle face ids."""
    n_tri = len(piece.mesh.faces)
    oid = int(m3.Manifold.reserve_ids(1))
    mesh = m3.Mesh(vert_properties=np.asarray(piece.mesh.vertices, dtype=np.float32),
                   tri_verts=np.asarray(piece.mesh.faces, dtype=np.uint32),
                   run_index=np.array([0, 3 * n_tri], dtype=np.uint32),
                   run_original_id=np.array([oid], dtype=np.uint32),
                   face_id=np.arange(n_tri, dtype=np.uint32))
    solid = m3.Manifold(mesh)
    if solid.status() != m3.Error.NoError:
        raise ValueError(f"piece is not a closed manifold: {solid.status()}")
    return solid, oid


def _labels_from_provenance(out: m3.Mesh, by_id: dict[int, np.ndarray]) -> np.ndarray | None:
    run_index = np.asarray(out.run_index, dtype=np.int64) // 3
    run_ids = np.asarray(out.run_original_id, dtype=np.int64)
    face_id = np.asarray(out.face_id, dtype=np.int64)
    n_tri = len(np.asarray(out.tri_verts))
    if len(face_id) != n_tri or len(run_ids) == 0:
        return None
    labels = np.empty(n_tri, dtype=np.int64)
    for k, oid in enumerate(run_ids):
        lo, hi = run_index[k], run_index[k + 1]
        if oid not in by_id:
            return None
        labels[lo:hi] = by_id[oid][face_id[lo:hi]]
    return labels


def _labels_from_nearest(mesh: trimesh.Trimesh, pieces: list[Piece]) -> np.ndarray:
    centroids = np.concatenate([p.mesh.triangles_center for p in pieces])
    labels = np.concatenate([p.labels for p in pieces])
    _, idx = cKDTree(centroids).query(mesh.triangles_center)
    return labels[idx]


def assemble(adds: list[Piece], subs: list[Piece] = ()) -> tuple[trimesh.Trimesh, np.ndarray]:
    """Union ``adds``, subtract ``subs`` (manifold3d), and return (mesh, per-face part ids)."""
    pieces = list(adds) + list(subs)
    tagged = [_to_manifold(p) for p in pieces]
    solids = [s for s, _ in tagged]
    by_id = {oid: p.labels for (_, oid), p in zip(tagged, pieces)}
    result = m3.Manifold.batch_boolean(solids[: len(adds)], m3.OpType.Add)
    if subs:
        cut = m3.Manifold.batch_boolean(solids[len(adds):], m3.OpType.Add)
        result = result - cut
    out = result.to_mesh()
    mesh = trimesh.Trimesh(vertices=np.asarray(out.vert_properties)[:, :3].astype(np.float64),
                           faces=np.asarray(out.tri_verts, dtype=np.int64), process=False)
    labels = _labels_from_provenance(out, by_id)
    if labels is None:
        labels = _labels_from_nearest(mesh, pieces)
    return mesh, labels


def finish(adds: list[Piece], params: dict, subs: list[Piece] = (), center_xy: bool = False) -> FamilyResult:
    """Assemble the pieces, rest the solid on z=0 (optionally centre its bounding box in x, y)."""
    mesh, labels = assemble(adds, subs)
    shift = np.array([0.0, 0.0, -mesh.bounds[0, 2]])
    if center_xy:
        shift[:2] = -mesh.bounds.mean(axis=0)[:2]
    mesh.apply_translation(shift)
    clean = {k: (v if isinstance(v, str) else float(v)) for k, v in params.items()}
    return FamilyResult(mesh, labels, clean)
