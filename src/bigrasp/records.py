"""Typed records that move between the stages: one sampled, annotated object."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass
class ObjectRecord:
    """One object of a dataset, as stored in ``<dataset>/<id>.npz``.

    Coordinates ``points`` are in the mesh's own frame and units converted to metres; the
    normalised frame (``bigrasp.objects.frame``) is ``(points - center) / scale``.
    """

    id: str
    category: str
    split: str                 # "train" | "test"
    points: np.ndarray         # (N, 3) float32, metres, mesh frame (after unit/up conversion)
    normals: np.ndarray        # (N, 3) float32, unit outward normals
    part_ids: np.ndarray       # (N,) int64, PART_NAMES index or -1 when unknown
    saliency: np.ndarray       # (N,) float32, single-hand saliency S in [0, 1]
    labels: np.ndarray         # (N,) int64, bimanual labels L in {0, 1 (right), 2 (left)}
    center: np.ndarray         # (3,) float64, centre of mass of the solid (p_center), metres
    scale: float               # radius of the farthest point from center, metres
    mesh_path: str             # the mesh this record was sampled from (metres, z up)

    @property
    def n_points(self) -> int:
        return int(self.points.shape[0])

    @property
    def normalised_points(self) -> np.ndarray:
        return ((self.points - self.center) / self.scale).astype(np.float32)  # (N, 3)

    def to_mesh_frame(self, normalised: np.ndarray) -> np.ndarray:
        return np.asarray(normalised) * self.scale + self.center

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        tmp = path.with_suffix(".tmp.npz")
        np.savez_compressed(
            tmp, id=self.id, category=self.category, split=self.split,
            points=self.points.astype(np.float32), normals=self.normals.astype(np.float32),
            part_ids=self.part_ids.astype(np.int64), saliency=self.saliency.astype(np.float32),
            labels=self.labels.astype(np.int64), center=np.asarray(self.center, np.float64),
            scale=np.float64(self.scale), mesh_path=self.mesh_path,
        )
        tmp.replace(path)  # atomic: a reader never sees half a file
        return path

    @classmethod
    def load(cls, path: str | Path) -> "ObjectRecord":
        with np.load(path, allow_pickle=False) as z:
            return cls(
                id=str(z["id"]), category=str(z["category"]), split=str(z["split"]),
                points=z["points"], normals=z["normals"], part_ids=z["part_ids"],
                saliency=z["saliency"], labels=z["labels"], center=z["center"],
                scale=float(z["scale"]), mesh_path=str(z["mesh_path"]),
            )
