"""Dataset configuration (the ``data`` group of ``conf/``)."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..objects.parts import CATEGORIES

MESH_SUFFIXES = (".obj", ".stl", ".ply", ".glb", ".gltf", ".off")


@dataclass
class DataConfig:
    name: str = "default"                 # the folder under ``root``
    source: str = "generated"             # "generated" (the embedded families) | "meshes" (a user's folder)
    root: str = "data"                    # relative paths are under the project home
    path: str | None = None               # the mesh folder when source == "meshes"
    categories: list[str] = field(default_factory=lambda: list(CATEGORIES))
    train_categories: list[str] | None = None   # None: every category has training objects
    objects_per_category: int = 16       # generated objects per category (train + test)
    train_per_category: int = 6          # of which in the training split (the paper: a small set)
    # generated objects per category beyond those, in the validation split: where the grasp
    # stage's weights and thresholds are chosen (``grasp.split=val``), never on the test objects
    val_per_category: int = 6
    stratify_styles: bool = False         # training objects chosen to cover each family's styles
    n_points: int = 5000                  # surface points per object (the paper: 5000)
    units: str = "auto"                   # "auto" | "m" | "mm" for user meshes
    up: str = "z"                         # "z" | "y" for user meshes
    max_faces: int = 2_000_000            # a user mesh with more faces is refused
    disturbed: bool = False               # scramble bimanual annotations 3:1 (paper Sec. 4.3)
    workers: int = 2                      # processes for per-object stages

    def validate(self) -> None:
        bad = [c for c in self.categories if c not in CATEGORIES]
        if bad:
            raise ValueError(f"data.categories: unknown {bad}; choose from {list(CATEGORIES)}")
        if self.source not in ("generated", "meshes"):
            raise ValueError(f"data.source: '{self.source}' is not 'generated' or 'meshes'")
        if self.source == "meshes" and not self.path:
            raise ValueError("data.path: a folder of meshes is required with data=meshes")
        if self.objects_per_category < 1 or self.n_points < 16:
            raise ValueError("data.objects_per_category must be >= 1 and data.n_points >= 16")
        if not isinstance(self.val_per_category, int) or self.val_per_category < 0:
            raise ValueError(f"data.val_per_category must be an integer >= 0, got {self.val_per_category!r}")
        if self.train_per_category < 0 or self.max_faces < 1 or self.workers < 1:
            raise ValueError(f"data.train_per_category must be >= 0, data.max_faces and data.workers >= 1, got "
                             f"{self.train_per_category}, {self.max_faces} and {self.workers}")
        if self.units not in ("auto", "m", "mm") or self.up not in ("z", "y"):
            raise ValueError(f"data.units/up: got '{self.units}'/'{self.up}', expected auto|m|mm and z|y")

    def mesh_folder(self) -> Path:
        """The user's mesh folder (``source == "meshes"``), resolved; ``InputError`` if it is not one."""
        from ..errors import InputError

        folder = Path(self.path).expanduser()
        if not folder.is_dir():
            raise InputError(folder, "data.path is not a folder" if folder.exists() else "no such folder (data.path)")
        return folder.resolve()

    def n_train(self, category: str) -> int:
        """Training objects for a category: ``train_per_category``, always leaving one for test."""
        if self.train_categories is not None and category not in self.train_categories:
            return 0
        return max(0, min(self.train_per_category, self.objects_per_category - 1))
