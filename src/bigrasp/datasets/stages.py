"""The per-object stages of building a dataset. Each reads the previous stage's file and writes
its own under ``<dataset>/stages/<stage>/<id>.npz`` (or the mesh under ``meshes/``), so a stage can
be cached, re-run or inspected on its own.

mesh      generated family object or a user's mesh (repaired, metres, z up) -> meshes/<id>.obj
sample    blue-noise surface points, normals, part ids, the normalised frame
saliency  simulated crowd pairwise choices -> rank fit -> single-hand saliency S
bimanual  30 simulated users' boxes -> vote -> labels L (or a user's label file)
"""
from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import trimesh

from ..errors import InputError
from .plan import ObjectSpec

log = logging.getLogger("bigrasp.data")


def mesh_file(root: Path, oid: str) -> Path:
    return root / "meshes" / f"{oid}.obj"


def stage_file(root: Path, stage: str, oid: str) -> Path:
    return root / "stages" / stage / f"{oid}.npz"


def make_mesh(spec: ObjectSpec, root: Path, units: str, up: str, max_faces: int) -> dict:
    """Write the object's mesh (metres, z up) and its face part ids; returns provenance."""
    out = mesh_file(root, spec.id)
    out.parent.mkdir(parents=True, exist_ok=True)
    if spec.source.startswith("generated:"):
        from ..objects.families import generate_object

        pm = generate_object(spec.category, spec.seed)
        mesh, parts, units_used, notes = pm.mesh, pm.face_parts, "m", []
    else:
        from ..objects.mesh_io import load_mesh

        loaded = load_mesh(spec.source, units=units, up=up, max_faces=max_faces)
        mesh, units_used, notes = loaded.mesh, loaded.units_detected, list(loaded.notes)
        parts = np.full(len(mesh.faces), -1, dtype=np.int64)
        for n in notes:
            log.info("%s: %s", spec.source, n)
    _export_obj(mesh, out)
    np.save(out.with_suffix(".parts.npy"), np.asarray(parts, dtype=np.int64))
    # how the file was read: a label file beside it is in the file's own units and axes
    out.with_suffix(".frame.json").write_text(json.dumps({"units": units_used, "up": up if not
                                                          spec.source.startswith("generated:") else "z"}))
    return {"id": spec.id, "units": units_used, "notes": notes, "faces": int(len(mesh.faces))}


def _export_obj(mesh: trimesh.Trimesh, path: Path) -> None:
    tmp = path.with_suffix(".tmp.obj")
    tmp.write_text(trimesh.exchange.obj.export_obj(mesh, include_normals=False, include_texture=False))
    tmp.replace(path)


def load_stage_mesh(root: Path, oid: str) -> tuple[trimesh.Trimesh, np.ndarray]:
    path = mesh_file(root, oid)
    mesh = trimesh.load(path, force="mesh", process=False)
    parts = np.load(path.with_suffix(".parts.npy"))
    return mesh, parts


def sample(spec: ObjectSpec, root: Path, n_points: int) -> None:
    from ..objects.frame import frame_from_mesh
    from ..objects.sampling import sample_surface

    mesh, parts = load_stage_mesh(root, spec.id)
    s = sample_surface(mesh, n_points, seed=spec.seed, face_parts=parts)
    frame = frame_from_mesh(mesh, s.points)
    _save(stage_file(root, "sample", spec.id), points=s.points, normals=s.normals,
          part_ids=s.part_ids, face_index=s.face_index, center=frame.center, scale=frame.scale)


def single_hand(spec: ObjectSpec, root: Path, crowd_cfg) -> None:
    from ..annotation.rank_fit import single_hand_saliency

    smp = _load(stage_file(root, "sample", spec.id))
    if (smp["part_ids"] < 0).all():   # a user's mesh without parts: nothing for the crowd to prefer
        _save(stage_file(root, "saliency", spec.id), s=np.zeros(len(smp["points"]), np.float32),
              spearman=np.nan, n_comparisons=0, annotated=False)
        return
    rng = np.random.default_rng(spec.seed + 1)
    res = single_hand_saliency(smp["points"], smp["normals"], smp["part_ids"], spec.category,
                               crowd_cfg, rng)
    _save(stage_file(root, "saliency", spec.id), s=res.s, spearman=res.spearman,
          n_comparisons=res.n_comparisons, annotated=True)


def bimanual(spec: ObjectSpec, root: Path, bimanual_cfg, disturbed: bool) -> None:
    from ..annotation.bimanual import bimanual_labels

    smp = _load(stage_file(root, "sample", spec.id))
    label_file = _label_file(spec)
    if label_file is not None:
        frame_file = mesh_file(root, spec.id).with_suffix(".frame.json")
        frame = json.loads(frame_file.read_text()) if frame_file.is_file() else {}
        labels = transfer_labels(label_file, smp["points"], units=frame.get("units", "m"), up=frame.get("up", "z"))
    elif (smp["part_ids"] < 0).all():
        labels = np.zeros(len(smp["points"]), np.int64)
    else:
        rng = np.random.default_rng(spec.seed + 2)
        res = bimanual_labels(smp["points"], smp["normals"], smp["part_ids"], spec.category,
                              smp["center"], bimanual_cfg, rng, disturbed=disturbed)
        labels = res.labels
    _save(stage_file(root, "bimanual", spec.id), labels=np.asarray(labels, np.int64),
          from_file=str(label_file or ""))


def _label_file(spec: ObjectSpec) -> Path | None:
    if spec.source.startswith("generated:"):
        return None
    src = Path(spec.source)
    for cand in (src.with_suffix(".labels.txt"), src.with_suffix(".labels.csv"),
                 src.with_suffix(".labels.npy")):
        if cand.is_file():
            return cand
    return None


def transfer_labels(path: Path, points: np.ndarray, max_dist: float | None = None, *, units: str = "m",
                    up: str = "z") -> np.ndarray:
    """Per-point labels from a user's file onto our sampled ``points`` (metres, z up), by nearest
    labelled row within ``max_dist`` (default 2 % of the object's size). The rows ``x y z label`` are
    in the mesh file's own frame: ``units`` and ``up`` are how that file was read ("mm" rows are
    scaled to metres, "y" rows turned z up), as the mesh was. A file whose labelled rows all miss the
    surface is an error (rows in other units or axes), not a silently unlabelled object."""
    from scipy.spatial import cKDTree

    from ..objects.mesh_io import Y_UP_TO_Z_UP

    try:
        arr = np.load(path) if path.suffix == ".npy" else np.loadtxt(path, delimiter=None if path.suffix == ".txt" else ",", ndmin=2)
    except (ValueError, OSError) as exc:
        raise InputError(path, f"unreadable label file ({exc})") from exc
    if arr.ndim != 2 or arr.shape[1] < 4 or not np.isfinite(arr[:, :4]).all():
        raise InputError(path, "label file must have rows 'x y z label' with finite numbers")
    lab = arr[:, 3].astype(np.int64)
    if not np.isin(lab, (0, 1, 2)).all():
        raise InputError(path, "labels must be 0 (none), 1 (right hand) or 2 (left hand)")
    if not np.allclose(arr[:, 3], lab):
        raise InputError(path, "labels must be whole numbers 0, 1 or 2")
    xyz = arr[:, :3] * (1e-3 if units == "mm" else 1.0)
    if up == "y":
        xyz = xyz @ Y_UP_TO_Z_UP.T
    size = float(np.ptp(points, axis=0).max())
    limit = max_dist if max_dist is not None else 0.02 * size
    dist, idx = cKDTree(xyz).query(points)
    out = lab[idx]
    out[dist > limit] = 0
    if (lab > 0).any() and not (out > 0).any():
        raise InputError(path, f"no labelled row lies within {limit:.3g} m of the mesh's surface: write the "
                               f"rows in the mesh file's own units and axes (read as {units}, {up} up)")
    return out


def _save(path: Path, **arrays) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, **arrays)
    tmp.replace(path)


def _load(path: Path) -> dict:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}
