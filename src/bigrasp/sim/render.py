"""A small picture of a PyBullet scene with the CPU tiny renderer (works in DIRECT mode)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet as p


def render_png(cid: int, target, size: tuple[int, int], path: str | Path, distance: float = 0.6,
               yaw: float = 45.0, pitch: float = -25.0) -> Path:
    """Render ``size`` = (width, height) pixels looking at ``target`` and save a PNG."""
    from PIL import Image
    w, h = int(size[0]), int(size[1])
    view = p.computeViewMatrixFromYawPitchRoll(list(map(float, target)), distance, yaw, pitch, 0.0, 2,
                                               physicsClientId=cid)
    proj = p.computeProjectionMatrixFOV(50.0, w / h, 0.01, 10.0, physicsClientId=cid)
    img = p.getCameraImage(w, h, view, proj, renderer=p.ER_TINY_RENDERER, physicsClientId=cid)
    rgba = np.reshape(np.asarray(img[2], dtype=np.uint8), (h, w, 4))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(rgba[..., :3]).save(path)
    return path
