"""Loading and validating user meshes (OBJ, STL, PLY, GLB, OFF) into metres, z up.

Every unusable input raises ``InputError(path, reason)`` with a one-line reason; nothing here
prints or warns. Units (docs/data.md): "auto" reads a largest extent over 5 as millimetres
(and says so in ``notes``); after unit handling a largest extent below 1 mm or above 10 m is
rejected as an absurd scale.
"""
from __future__ import annotations

import json
import logging
import re
import struct
import warnings
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np
import trimesh

from bigrasp.errors import InputError
from bigrasp.objects.repair import RepairConfig, RepairResult, repair_mesh

log = logging.getLogger(__name__)

SUPPORTED_SUFFIXES = (".obj", ".stl", ".ply", ".glb", ".off")
AUTO_MM_EXTENT = 5.0  # an extent above this (in file units) is read as millimetres
MIN_EXTENT_M = 1e-3
MAX_EXTENT_M = 10.0
# y-up to z-up: +90 degrees about x, (x, y, z) -> (x, -z, y); a proper rotation keeps winding
Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


@dataclass
class LoadedMesh:
    """A validated, repaired mesh in metres with z up."""

    mesh: trimesh.Trimesh
    source_path: Path
    units_detected: str  # "m" or "mm": the units the file was read in
    notes: list[str] = field(default_factory=list)
    repair: RepairResult | None = None  # face counts, components, face_map


def load_mesh(path: str | Path, *, units: str = "auto", up: str = "z",
              max_faces: int = 2_000_000, repair: RepairConfig | None = None) -> LoadedMesh:
    """Read, validate, convert to metres / z up, and repair a mesh file."""
    path = Path(path)
    if units not in ("auto", "m", "mm"):
        raise InputError(path, f"units must be 'auto', 'm' or 'mm', got {units!r}")
    if up not in ("z", "y"):
        raise InputError(path, f"up must be 'z' or 'y', got {up!r}")
    _check_file(path)
    n_cheap = count_faces_cheaply(path)
    if n_cheap is not None and n_cheap > max_faces:
        raise InputError(path, f"too many faces ({n_cheap} > max_faces={max_faces})")
    mesh, n_parts = read_raw_mesh(path)
    if len(mesh.faces) > max_faces:
        raise InputError(path, f"too many faces ({len(mesh.faces)} > max_faces={max_faces})")
    validate_geometry(path, mesh)
    mesh.remove_unreferenced_vertices()  # stray vertices must not decide units or scale
    notes = [f"concatenated {n_parts} meshes from a scene"] if n_parts > 1 else []
    units_detected = _apply_units(mesh, units, notes, path)
    if up == "z" and path.suffix.lower() == ".glb":
        log.warning("%s: glTF is y-up by its specification, but this mesh is read z-up: pass --up y "
                    "(data.up=y) if the object lies on its side", path)
    if up == "y":
        mesh.vertices = mesh.vertices @ Y_UP_TO_Z_UP.T
        notes.append("rotated y-up to z-up")
    _check_scale(path, mesh)
    result = repair_mesh(mesh, repair)
    if len(result.mesh.faces) == 0:
        raise InputError(path, "no usable faces left after repair")
    notes.extend(result.notes)
    return LoadedMesh(result.mesh, path, units_detected, notes, result)


def _check_file(path: Path) -> None:
    if not path.exists():
        raise InputError(path, "file not found")
    if path.is_dir():
        raise InputError(path, "is a directory, not a mesh file")
    if path.suffix.lower() not in SUPPORTED_SUFFIXES:
        raise InputError(path, f"unsupported file type '{path.suffix}' "
                               f"(expected one of {', '.join(SUPPORTED_SUFFIXES)})")
    if path.stat().st_size == 0:
        raise InputError(path, "empty file")


@contextmanager
def _quiet_trimesh() -> Iterator[None]:
    """Silence trimesh's logger and numpy/Python warnings (missing textures, odd headers)."""
    logger = logging.getLogger("trimesh")
    level = logger.level
    logger.setLevel(logging.CRITICAL)
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            yield
    finally:
        logger.setLevel(level)


def read_raw_mesh(path: Path) -> tuple[trimesh.Trimesh, int]:
    """Parse without processing or materials; scenes are concatenated. Returns (mesh, parts)."""
    try:
        with _quiet_trimesh():
            loaded = trimesh.load(str(path), process=False, skip_materials=True)
            mesh_and_parts = _as_single_mesh(path, loaded)
    except InputError:
        raise
    except Exception as exc:  # trimesh raises many types on junk input
        raise InputError(path, f"not a readable mesh ({type(exc).__name__}: {str(exc)[:80]})")
    return mesh_and_parts


def _as_single_mesh(path: Path, loaded: object) -> tuple[trimesh.Trimesh, int]:
    n_parts = 1
    if isinstance(loaded, trimesh.Scene):
        geoms = list(loaded.dump()) if loaded.geometry else []
        meshes = [g for g in geoms if isinstance(g, trimesh.Trimesh)]
        if not meshes:
            if any(isinstance(g, trimesh.PointCloud) for g in geoms):
                raise InputError(path, "no faces (the file holds only a point cloud)")
            raise InputError(path, "not a mesh (no geometry could be read)")
        n_parts = len(meshes)
        loaded = meshes[0] if n_parts == 1 else trimesh.util.concatenate(meshes)
    if isinstance(loaded, trimesh.PointCloud):
        raise InputError(path, f"no faces (a point cloud of {len(loaded.vertices)} vertices)")
    if not isinstance(loaded, trimesh.Trimesh):
        raise InputError(path, f"not a mesh (read a {type(loaded).__name__})")
    # a plain mesh with no visuals: keeps repair from carrying UVs and materials
    plain = trimesh.Trimesh(np.asarray(loaded.vertices, float),
                            np.asarray(loaded.faces, np.int64), process=False, validate=False)
    return plain, n_parts


def validate_geometry(path: Path, mesh: trimesh.Trimesh) -> None:
    """Reject meshes with no faces, bad indices, non-finite coordinates or zero area."""
    if len(mesh.faces) == 0:
        raise InputError(path, f"no faces (a point cloud of {len(mesh.vertices)} vertices)")
    faces = np.asarray(mesh.faces)
    if faces.min() < 0 or faces.max() >= len(mesh.vertices):
        raise InputError(path, "face indices refer to missing vertices")
    if not np.isfinite(mesh.vertices[np.unique(faces)]).all():  # unused vertices don't matter
        raise InputError(path, "NaN or infinite vertex coordinates")
    with np.errstate(all="ignore"):
        area = mesh.area_faces  # (F,)
    if not (area > 0).any():
        raise InputError(path, f"all {len(faces)} faces are degenerate (zero area)")


def body_extent(mesh: trimesh.Trimesh, share: float = 0.999) -> float:
    """The largest extent of the box holding ``share`` of the surface area (area-weighted quantiles of
    the faces' corners, per axis): a loose speck far from the body, which repair drops later, must not
    decide the units or fail the scale check. Never more than the full extent."""
    with np.errstate(all="ignore"):
        area = np.repeat(np.nan_to_num(mesh.area_faces) / 3.0, 3)          # each corner a third
    centres = np.asarray(mesh.vertices)[np.asarray(mesh.faces).reshape(-1)]
    if not area.sum() > 0:
        return float(mesh.extents.max())
    order_lo, order_hi = (1.0 - share) / 2.0, 1.0 - (1.0 - share) / 2.0
    spans = []
    for axis in range(3):
        idx = np.argsort(centres[:, axis])
        cdf = np.cumsum(area[idx]) / area.sum()
        lo = centres[idx[min(np.searchsorted(cdf, order_lo), len(idx) - 1)], axis]
        hi = centres[idx[min(np.searchsorted(cdf, order_hi), len(idx) - 1)], axis]
        spans.append(hi - lo)
    return float(min(max(spans), mesh.extents.max()))


def _apply_units(mesh: trimesh.Trimesh, units: str, notes: list[str], path: Path | None = None) -> str:
    extent = body_extent(mesh)
    if units == "mm" or (units == "auto" and extent > AUTO_MM_EXTENT):
        mesh.vertices = mesh.vertices * 1e-3
        if units == "auto":
            notes.append(f"largest extent {extent:.4g} > {AUTO_MM_EXTENT:g}: read as millimetres")
            log.warning("%s: largest extent %.4g > %g in file units: read as millimetres (a model in cm "
                        "would come out 10x too small: pass --units / data.units if so)", path, extent,
                        AUTO_MM_EXTENT)
        else:
            notes.append("scaled from millimetres to metres")
        return "mm"
    return "m"


def _check_scale(path: Path, mesh: trimesh.Trimesh) -> None:
    extent = body_extent(mesh)
    if extent < MIN_EXTENT_M:
        raise InputError(path, f"absurd scale: largest extent {extent:.3g} m is below 1 mm")
    if extent > MAX_EXTENT_M:
        raise InputError(path, f"absurd scale: largest extent {extent:.3g} m is above 10 m")


def count_faces_cheaply(path: Path) -> int | None:
    """Face count from the file's header or a byte scan, before any parsing; None if unknown.

    OBJ counts ``f`` records (a polygon counts once, so this is a lower bound on triangles).
    """
    counters = {".stl": _count_stl, ".ply": _count_ply, ".off": _count_off,
                ".obj": _count_obj, ".glb": _count_glb}
    try:
        return counters[path.suffix.lower()](path)
    except Exception:  # a malformed header is reported by the real parser
        return None


def _count_obj(path: Path) -> int:
    data = path.read_bytes()
    return data.count(b"\nf ") + data.count(b"\nf\t") + int(data.startswith(b"f "))


def _count_stl(path: Path) -> int | None:
    size = path.stat().st_size
    with path.open("rb") as fh:
        head = fh.read(84)
    if len(head) == 84:
        (n,) = struct.unpack("<I", head[80:84])
        if 84 + 50 * n == size:
            return n
    return path.read_bytes().count(b"endfacet")


def _count_ply(path: Path) -> int | None:
    with path.open("rb") as fh:
        header = fh.read(4096).split(b"end_header")[0]
    match = re.search(rb"element\s+face\s+(\d+)", header)
    return int(match.group(1)) if match else None


def _count_off(path: Path) -> int | None:
    with path.open("rb") as fh:
        lines = [ln.split(b"#")[0].strip() for ln in fh.read(4096).splitlines()]
    tokens = b" ".join(ln for ln in lines if ln).split()
    if not tokens or not tokens[0].endswith(b"OFF"):
        return None
    return int(tokens[2])  # "OFF" nv nf ne, header on one line or two


def _count_glb(path: Path) -> int | None:
    with path.open("rb") as fh:
        magic, _, _ = struct.unpack("<4sII", fh.read(12))
        length, kind = struct.unpack("<I4s", fh.read(8))
        if magic != b"glTF" or kind != b"JSON":
            return None
        gltf = json.loads(fh.read(length))
    accessors = gltf.get("accessors", [])
    total = 0
    for mesh in gltf.get("meshes", []):
        for prim in mesh.get("primitives", []):
            if "indices" in prim:
                total += accessors[prim["indices"]]["count"] // 3
            elif "POSITION" in prim.get("attributes", {}):
                total += accessors[prim["attributes"]["POSITION"]]["count"] // 3
    return total
