"""Pictures of a PyBullet scene with the CPU tiny renderer (works in DIRECT mode).

The lift test's ``sim.png`` is a strip: the scene as loaded (hands at the synthesised pose, before
any step) and at the end of the lift, from the same camera, which frames the object closely
(``framing_distance``) so the hands can be made out.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet as p


def framing_distance(cid: int, body: int, fov_deg: float = 50.0, margin: float = 1.6) -> float:
    """A camera distance (m) at which ``body``'s bounding box, ``margin`` times enlarged, fills the view."""
    lo, hi = (np.asarray(v, float) for v in p.getAABB(body, physicsClientId=cid))
    radius = 0.5 * float(np.linalg.norm(hi - lo))
    return max(0.15, margin * radius / np.tan(np.deg2rad(fov_deg) / 2))


def render_rgb(cid: int, target, size: tuple[int, int], distance: float = 0.6, yaw: float = 45.0,
               pitch: float = -25.0, fov_deg: float = 50.0) -> np.ndarray:
    """(height, width, 3) uint8 picture of the scene looking at ``target`` from ``distance``."""
    w, h = int(size[0]), int(size[1])
    view = p.computeViewMatrixFromYawPitchRoll(list(map(float, target)), float(distance), yaw, pitch, 0.0, 2,
                                               physicsClientId=cid)
    proj = p.computeProjectionMatrixFOV(fov_deg, w / h, 0.01, 10.0, physicsClientId=cid)
    img = p.getCameraImage(w, h, view, proj, renderer=p.ER_TINY_RENDERER, physicsClientId=cid)
    return np.reshape(np.asarray(img[2], dtype=np.uint8), (h, w, 4))[..., :3].copy()


def save_strip(frames: list[tuple[str, np.ndarray]], path: str | Path) -> Path:
    """The pictures side by side, each with its caption above it, as one PNG."""
    from PIL import Image, ImageDraw
    h = max(im.shape[0] for _, im in frames)
    band = 22
    strip = Image.new("RGB", (sum(im.shape[1] for _, im in frames), h + band), "white")
    draw = ImageDraw.Draw(strip)
    x = 0
    for caption, im in frames:
        strip.paste(Image.fromarray(im), (x, band))
        draw.text((x + 6, 4), caption, fill=(0, 0, 0))
        x += im.shape[1]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    strip.save(path)
    return path


def render_png(cid: int, target, size: tuple[int, int], path: str | Path, distance: float = 0.6,
               yaw: float = 45.0, pitch: float = -25.0) -> Path:
    """Render ``size`` = (width, height) pixels looking at ``target`` and save a PNG."""
    from PIL import Image
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(render_rgb(cid, target, size, distance, yaw, pitch)).save(path)
    return path
