"""Clean-up of real (scanned or user-supplied) meshes before sampling.

Scans such as the YCB Google-16k meshes arrive with vertices split along UV seams, zero-area
slivers, a few loose two-triangle specks and inconsistent winding. ``repair_mesh`` turns them
into one consistently wound (and, where it can, watertight) surface and says what it did, in
plain words, so the loader can log it.

Component rule: faces are grouped into edge-connected components; a component is kept when
its surface area is at least ``min_component_area_ratio`` (default 1 %) of the largest
component's area. Loose specks are dropped, but a second real body (e.g. the separate spray
head of a scanned bottle, ~29 % of the body's area) is kept.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import trimesh

_TRIMESH_LOG = logging.getLogger("trimesh")


@dataclass
class RepairConfig:
    """Parameters of ``repair_mesh``."""

    merge_vertices: bool = True
    min_component_area_ratio: float = 0.01  # keep components with area >= 1 % of the largest
    fill_holes: bool = True
    degenerate_height: float = 1e-10  # metres; faces with a smaller height are degenerate


@dataclass
class RepairResult:
    """A repaired mesh plus what was done to it."""

    mesh: trimesh.Trimesh
    face_map: np.ndarray  # (F_new,) index of the source face of every output face, -1 if added
    notes: list[str] = field(default_factory=list)
    faces_before: int = 0
    faces_after: int = 0
    components_found: int = 0
    components_kept: int = 0


def repair_mesh(mesh: trimesh.Trimesh, config: RepairConfig | None = None) -> RepairResult:
    """Merge seam duplicates, drop degenerate/duplicate faces and loose specks, orient, fill holes.

    The input is not modified. ``face_map`` lets per-face data (part labels) follow the faces.
    """
    cfg = config or RepairConfig()
    out = trimesh.Trimesh(np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64),
                          process=False, validate=False)
    face_map = np.arange(len(out.faces))  # (F,)
    res = RepairResult(mesh=out, face_map=face_map, faces_before=len(out.faces))
    if cfg.merge_vertices:
        _merge_duplicate_vertices(res)
    _drop_bad_faces(res, cfg.degenerate_height)
    _keep_meaningful_components(res, cfg.min_component_area_ratio)
    _orient_faces(res)
    if cfg.fill_holes and not res.mesh.is_watertight:
        _fill_small_holes(res)
    res.mesh.remove_unreferenced_vertices()
    res.faces_after = len(res.mesh.faces)
    state = "watertight" if res.mesh.is_watertight else "not watertight"
    res.notes.append(f"faces {res.faces_before} -> {res.faces_after}; mesh is {state}")
    return res


def _update_faces(res: RepairResult, keep: np.ndarray) -> None:
    """Keep faces by boolean mask or index array, carrying ``face_map`` along."""
    res.mesh.update_faces(keep)
    res.face_map = res.face_map[keep]


def _merge_duplicate_vertices(res: RepairResult) -> None:
    n_before = len(res.mesh.vertices)
    res.mesh.merge_vertices(merge_tex=True, merge_norm=True)
    merged = n_before - len(res.mesh.vertices)
    if merged:
        res.notes.append(f"merged {merged} duplicate vertices (e.g. UV seams)")


def _drop_bad_faces(res: RepairResult, height: float) -> None:
    good = res.mesh.nondegenerate_faces(height=height)
    if (~good).any():
        res.notes.append(f"dropped {int((~good).sum())} degenerate faces")
        _update_faces(res, good)
    unique = res.mesh.unique_faces()
    if (~unique).any():
        res.notes.append(f"dropped {int((~unique).sum())} duplicate faces")
        _update_faces(res, unique)


def face_component_labels(mesh: trimesh.Trimesh) -> np.ndarray:
    """Edge-connected component label of every face. # (F,) int"""
    return trimesh.graph.connected_component_labels(
        mesh.face_adjacency, node_count=len(mesh.faces))


def _keep_meaningful_components(res: RepairResult, min_ratio: float) -> None:
    if len(res.mesh.faces) == 0:     # every face was degenerate: the caller reports "no usable faces"
        return
    labels = face_component_labels(res.mesh)  # (F,)
    areas = np.bincount(labels, weights=res.mesh.area_faces)  # (C,)
    keep_comp = areas >= min_ratio * areas.max()
    res.components_found = len(areas)
    res.components_kept = int(keep_comp.sum())
    dropped = res.components_found - res.components_kept
    if dropped:
        res.notes.append(
            f"dropped {dropped} loose component(s) with area < {min_ratio:.0%} of the largest; "
            f"kept {res.components_kept} of {res.components_found}")
        _update_faces(res, keep_comp[labels])
    else:
        res.notes.append(f"kept all {res.components_found} component(s)")


def _orient_faces(res: RepairResult) -> None:
    """Make winding consistent, then point every component's normals outward.

    Closed components are flipped when their enclosed volume is negative (trimesh). Open ones
    (scans with holes) use the same test with the signed volume taken about the component's
    own centroid, which is right whenever the patch mostly wraps around its inside.
    """
    mesh = res.mesh
    before = mesh.faces.copy()
    trimesh.repair.fix_winding(mesh)
    labels = face_component_labels(mesh)
    flip = np.zeros(len(mesh.faces), dtype=bool)
    tris = mesh.triangles  # (F, 3, 3)
    for comp in np.unique(labels):
        idx = np.flatnonzero(labels == comp)
        local = tris[idx] - tris[idx].reshape(-1, 3).mean(axis=0)
        signed = np.einsum("ij,ij->i", local[:, 0], np.cross(local[:, 1], local[:, 2])).sum()
        flip[idx] = signed < 0.0
    if flip.any():
        mesh.faces[flip] = mesh.faces[flip][:, ::-1]
        mesh._cache.clear()
    changed = int((mesh.faces != before).any(axis=1).sum())
    if changed:
        res.notes.append(f"re-oriented {changed} faces (consistent winding, normals outward)")


def _fill_small_holes(res: RepairResult) -> None:
    """Close holes trimesh can fill (triangular/quad gaps); added faces map to -1."""
    n_before = len(res.mesh.faces)
    level = _TRIMESH_LOG.level
    _TRIMESH_LOG.setLevel(logging.ERROR)
    try:
        trimesh.repair.fill_holes(res.mesh)
    finally:
        _TRIMESH_LOG.setLevel(level)
    added = len(res.mesh.faces) - n_before
    if added > 0:
        res.face_map = np.concatenate([res.face_map, np.full(added, -1, dtype=np.int64)])
        res.notes.append(f"filled small holes with {added} faces")
