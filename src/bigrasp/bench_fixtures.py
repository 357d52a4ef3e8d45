"""Inputs of `bigrasp bench` (:mod:`bigrasp.bench`): synthetic labelled clouds, a generated mesh
written as OBJ, a two-handed object with target patches, and a freshly initialised model set."""
from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch

if TYPE_CHECKING:
    from .bench import BenchConfig


def synthetic_bimanual_object(seed: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """A labelled cylinder-with-handle cloud in the normalised frame: (points (n, 3), labels (n,)).
    The handle blob (10 % of the points) is the right hand (1), a patch on the far side of the
    body the left hand (2), the rest unlabelled (0) -- like a mug grasped by handle and body."""
    rng = np.random.default_rng(seed)
    n_h = max(n // 10, 1)
    theta, z = rng.uniform(0, 2 * np.pi, n - n_h), rng.uniform(-1.0, 1.0, n - n_h)
    r = 0.5 + 0.02 * (seed % 5)
    body = np.stack([r * np.cos(theta), r * np.sin(theta), z], axis=1)
    handle = rng.normal([r + 0.3, 0.0, 0.2], 0.08, size=(n_h, 3))
    pts = np.concatenate([body, handle])
    pts = (pts - pts.mean(0)) / np.linalg.norm(pts - pts.mean(0), axis=1).max()
    labels = np.zeros(n, dtype=np.int64)
    labels[n - n_h:] = 1
    far = (pts[:, 0] < -0.3) & (np.abs(pts[:, 2] - 0.1) < 0.3)
    far[n - n_h:] = False
    labels[far] = 2
    return pts.astype(np.float32), labels


class Fixtures:
    """Objects shared by the sections, built on first use in a temporary folder."""

    def __init__(self, cfg: BenchConfig, folder: Path, tracking: dict | None = None) -> None:
        self.cfg, self.folder, self._cache = cfg, folder, {}
        self.tracking = tracking or {}      # the store whose champion the predict section times

    def _get(self, key: str, build: Callable[[], object]):
        if key not in self._cache:
            self._cache[key] = build()
        return self._cache[key]

    def predict_mesh_path(self) -> Path:
        def build():
            from .objects.families import generate_object
            path = self.folder / f"{self.cfg.predict_category}.obj"
            generate_object(self.cfg.predict_category, self.cfg.seed).mesh.export(path)
            return path
        return self._get("predict_mesh", build)

    def normalised_cloud(self) -> tuple[np.ndarray, np.ndarray]:
        """The predict object's ``n_points`` evenly sampled points (normalised frame) and normals."""
        def build():
            mesh, points, normals = load_and_sample(self.predict_mesh_path(), self.cfg)
            return normalise(mesh, points), normals
        return self._get("cloud", build)

    def grasp_object(self) -> dict:
        return self._get("grasp_object", lambda: grasp_object_fixture(self.cfg, self.folder))

    def bimanual_grasps(self):
        def build():
            from .grasp.optimise import optimise_bimanual
            g = self.grasp_object()
            return optimise_bimanual(g["left"], g["right"], g["mesh"], com=g["com"])
        return self._get("grasps", build)


def load_and_sample(path: Path, cfg: BenchConfig):
    from .objects.mesh_io import load_mesh
    from .objects.sampling import sample_surface
    mesh = load_mesh(path, units="m").mesh                        # read + validate + repair
    s = sample_surface(mesh, cfg.n_points, seed=cfg.seed)
    return mesh, s.points, s.normals


def normalise(mesh, points: np.ndarray) -> np.ndarray:
    from .objects.frame import frame_from_mesh
    return frame_from_mesh(mesh, points).to_normalised(points).astype(np.float32)


def grasp_object_fixture(cfg: BenchConfig, folder: Path) -> dict:
    """A generated two-handed object (metres), its OBJ file and two-slice-split target patches."""
    from .grasp.planners import two_slice_split_targets
    from .objects.families import generate_object
    from .objects.sampling import sample_surface
    mesh = generate_object(cfg.grasp_category, cfg.seed + 1).mesh
    path = folder / f"{cfg.grasp_category}.obj"
    mesh.export(path)
    s = sample_surface(mesh, 2000, seed=cfg.seed)
    com = np.asarray(mesh.center_mass, dtype=float)
    left, right = two_slice_split_targets(s.points, s.normals, np.random.default_rng(cfg.seed), com)
    return {"mesh": mesh, "path": path, "com": com, "left": left, "right": right, "points": s.points,
            "normals": s.normals}


def paper_model_set():
    """A freshly initialised ModelSet at the paper's widths (eval mode)."""
    from .model_set import InferenceConfig, ModelSet
    from .nets.bcpn import BCPN
    from .nets.correction import CorrectionModule
    from .nets.sspn import SSPN
    from .training.bspn_trainer import BSPNTrainConfig, build_bspn
    from .training.sspn_trainer import SSPNConfig
    torch.manual_seed(0)
    ms = ModelSet(SSPN(SSPNConfig().arch()), CorrectionModule(), build_bspn(BSPNTrainConfig()),
                  BCPN(), InferenceConfig())
    for m in (ms.sspn, ms.correction, ms.bspn, ms.bcpn):
        m.eval()
    return ms
