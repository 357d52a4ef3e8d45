"""Validation of the per-point arrays every annotation simulator takes."""
from __future__ import annotations

import numpy as np

from bigrasp.errors import InputError
from bigrasp.objects.parts import CATEGORIES, PART_NAMES, UNKNOWN_PART


def check_points(points: np.ndarray, name: str = "points") -> np.ndarray:
    """Return ``points`` as a finite float64 (N, 3) array or raise InputError."""
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 4:
        raise InputError(name, f"expected an (N, 3) array with N >= 4, got shape {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise InputError(name, "contains NaN or infinite coordinates")
    return pts


def check_normals(normals: np.ndarray, n: int) -> np.ndarray:
    """Return unit normals (N, 3); zero-length normals stay zero."""
    nrm = np.asarray(normals, dtype=np.float64)
    if nrm.shape != (n, 3) or not np.all(np.isfinite(nrm)):
        raise InputError("normals", f"expected a finite ({n}, 3) array, got shape {nrm.shape}")
    length = np.linalg.norm(nrm, axis=1, keepdims=True)
    return np.divide(nrm, length, out=np.zeros_like(nrm), where=length > 1e-12)


def check_part_ids(part_ids: np.ndarray, n: int) -> np.ndarray:
    """Return part ids as int64 (N,), each a PART_NAMES index or UNKNOWN_PART."""
    ids = np.asarray(part_ids)
    if ids.shape != (n,):
        raise InputError("part_ids", f"expected shape ({n},), got {ids.shape}")
    ids = ids.astype(np.int64)
    bad = (ids != UNKNOWN_PART) & ((ids < 0) | (ids >= len(PART_NAMES)))
    if np.any(bad):
        raise InputError("part_ids", f"ids outside [0, {len(PART_NAMES)}) or -1: {np.unique(ids[bad])[:5]}")
    return ids


def check_category(category: str) -> str:
    if category not in CATEGORIES:
        raise InputError("category", f"unknown category {category!r}; expected one of {CATEGORIES}")
    return category


def check_object(points, normals, part_ids, category):
    """Validate the common inputs; returns (points, normals, part_ids, category)."""
    pts = check_points(points)
    return pts, check_normals(normals, len(pts)), check_part_ids(part_ids, len(pts)), check_category(category)
