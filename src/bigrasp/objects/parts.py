"""The part vocabulary shared by the object families, the simulated annotators and the loaders.

Every generated mesh carries one part id per face; every sampled point inherits the id of the
face it lies on. Real meshes without labels use ``UNKNOWN_PART``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh

PART_NAMES: tuple[str, ...] = (
    "body",    # 0 main volume: mug cup, pot/pan bowl, vase belly, kettle body, tool shaft
    "handle",  # 1 the part a hand wraps around: mug/pan/pot handle, tool grip, kettle handle
    "spout",   # 2 kettle/pitcher spout
    "rim",     # 3 the lip around an opening (pan, pot, vase, mug)
    "lid",     # 4 a lid or cap
    "knob",    # 5 a small knob on a lid or a valve wheel
    "head",    # 6 tool head (hammer head, wrench jaw)
    "neck",    # 7 vase/bottle neck
    "base",    # 8 foot or bottom plate
    "flange",  # 9 CAD flange, bracket or lever arm
)
PART_ID: dict[str, int] = {name: i for i, name in enumerate(PART_NAMES)}
UNKNOWN_PART = -1

CATEGORIES: tuple[str, ...] = ("mug", "pot", "pan", "tool", "kitchen_pot", "vase", "kettle", "cad")


@dataclass
class PartMesh:
    """A watertight mesh in metres (z up) with a part id per face."""

    mesh: trimesh.Trimesh
    face_parts: np.ndarray  # (F,) int, indices into PART_NAMES
    category: str
    seed: int
    name: str
    params: dict = field(default_factory=dict)  # the sampled family parameters, for provenance

    def __post_init__(self) -> None:
        self.face_parts = np.asarray(self.face_parts, dtype=np.int64)
        if self.face_parts.shape != (len(self.mesh.faces),):
            raise ValueError(
                f"{self.name}: face_parts has shape {self.face_parts.shape}, "
                f"expected ({len(self.mesh.faces)},)"
            )

    def parts_present(self) -> list[str]:
        return [PART_NAMES[i] for i in np.unique(self.face_parts) if i >= 0]
