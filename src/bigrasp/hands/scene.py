"""Posed hands as meshes: a glTF scene of a grasp (``scene.glb``) and a shaded picture of it.

Each hand is its collision geometry made solid: a capsule mesh per finger segment and the palm box,
posed by forward kinematics, coloured per side (right orange, left blue); the object keeps its own
mesh, grey, and the target contacts are small spheres in the hand's colour. The scene is in the
frame and units of the object mesh it is given (metres in the grasp study; ``predict`` passes the
input's frame and units through ``to_input``).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
import trimesh
from scipy.spatial.transform import Rotation

from bigrasp.grasp.types import HandGrasp
from bigrasp.hands.kinematics import TorchHand
from bigrasp.hands.model import build_hand

COLOURS = {"right": (235, 125, 40, 255), "left": (45, 110, 220, 255), "object": (190, 190, 190, 255)}


def _capsule(p0: np.ndarray, p1: np.ndarray, radius: float) -> trimesh.Trimesh:
    axis = p1 - p0
    length = float(np.linalg.norm(axis))
    cap = trimesh.creation.capsule(height=max(length, 1e-6), radius=radius, count=[8, 8])
    cap.apply_translation([0, 0, -length / 2])          # trimesh's capsule runs from z=0 up: centre it
    if length > 1e-9:
        z = np.array([0.0, 0.0, 1.0])
        rot, _ = Rotation.align_vectors([axis / length], [z])
        T = np.eye(4)
        T[:3, :3] = rot.as_matrix()
        cap.apply_transform(T)
    cap.apply_translation((p0 + p1) / 2)
    return cap


def hand_mesh(grasp: HandGrasp) -> trimesh.Trimesh:
    """One posed hand (``grasp``: base position, xyzw quaternion, joints) as one mesh."""
    model = build_hand(grasp.side)
    hand = TorchHand(model, torch.float64)
    rot = Rotation.from_quat(np.asarray(grasp.quaternion, float)).as_matrix()
    with torch.no_grad():
        frames = hand.fk(torch.tensor(np.asarray(grasp.position, float)[None]), torch.tensor(rot[None]),
                         torch.tensor(np.asarray(grasp.joints, float)[None]))
        p0, p1 = (t[0].numpy() for t in hand.capsules(frames))
    parts = [_capsule(a, b, c.radius) for a, b, c in zip(p0, p1, model.capsules)]
    palm = trimesh.creation.box(extents=2 * np.asarray(model.palm_half_extents, float))
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = rot, rot @ np.asarray(model.palm_box_center, float) + np.asarray(grasp.position, float)
    palm.apply_transform(T)
    mesh = trimesh.util.concatenate(parts + [palm])
    mesh.visual.face_colors = COLOURS[grasp.side]
    return mesh


def grasp_scene(obj: trimesh.Trimesh, grasps: list[HandGrasp], targets: dict | None = None,
                to_input=None) -> trimesh.Scene:
    """A scene of the object and the posed hands (and the targets as 3 mm spheres). ``to_input``
    maps (N, 3) points from the grasp frame to the frame the scene is written in (default: none)."""
    scene = trimesh.Scene()
    o = obj.copy()
    o.visual.face_colors = COLOURS["object"]
    scene.add_geometry(o, geom_name="object")
    for g in grasps:
        h = hand_mesh(g)
        if to_input is not None:
            h.vertices = to_input(np.asarray(h.vertices))
        scene.add_geometry(h, geom_name=f"{g.side}_hand")
        for k, p in enumerate(np.asarray((targets or {}).get(g.side, np.zeros((0, 3))), float).reshape(-1, 3)[:64]):
            s = trimesh.creation.icosphere(subdivisions=1, radius=0.003)
            s.apply_translation(p)
            if to_input is not None:
                s.vertices = to_input(np.asarray(s.vertices))
            s.visual.face_colors = COLOURS[g.side]
            scene.add_geometry(s, geom_name=f"{g.side}_target_{k}")
    return scene


def save_scene_glb(path: str | Path, obj: trimesh.Trimesh, grasps: list[HandGrasp], targets: dict | None = None,
                   to_input=None) -> Path:
    """``grasp_scene`` written as binary glTF (opens in any glTF viewer)."""
    path = Path(path)
    path.write_bytes(grasp_scene(obj, grasps, targets, to_input).export(file_type="glb"))
    return path


def save_grasp_render(path: str | Path, obj: trimesh.Trimesh, grasps: list[HandGrasp], targets: dict | None = None,
                      title: str = "", views=((30.0, -60.0), (20.0, 30.0))) -> Path:
    """A shaded picture of the object and the posed hands from two views (elevation, azimuth in
    degrees), faces lit by their normal (matplotlib, no display needed)."""
    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    meshes = [(obj, np.array(COLOURS["object"][:3]) / 255.0)]
    meshes += [(hand_mesh(g), np.array(COLOURS[g.side][:3]) / 255.0) for g in grasps]
    allv = np.concatenate([np.asarray(m.vertices) for m, _ in meshes])
    lo, hi = allv.min(0), allv.max(0)
    centre, half = (lo + hi) / 2, 0.8 * (hi - lo).max() / 2
    fig = Figure(figsize=(4.2 * len(views), 4.2), dpi=110)
    light = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    for k, (elev, azim) in enumerate(views):
        ax = fig.add_subplot(1, len(views), k + 1, projection="3d")
        for mesh, colour in meshes:
            shade = 0.35 + 0.65 * np.clip(np.asarray(mesh.face_normals) @ light, 0, 1)
            faces = np.asarray(mesh.vertices)[np.asarray(mesh.faces)]
            if len(faces) > 20000:                    # a dense scan: every k-th face is enough for a picture
                keep = np.linspace(0, len(faces) - 1, 20000).astype(int)
                faces, shade = faces[keep], shade[keep]
            ax.add_collection3d(Poly3DCollection(faces, facecolors=shade[:, None] * colour, linewidths=0))
        for g in grasps:
            t = np.asarray((targets or {}).get(g.side, np.zeros((0, 3))), float).reshape(-1, 3)
            if len(t):
                ax.scatter(*t.T, s=6, color=np.array(COLOURS[g.side][:3]) / 255.0, depthshade=False)
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_zlim(centre[2] - half, centre[2] + half)
        ax.view_init(elev=elev, azim=azim)
        ax.set_axis_off()
    if title:
        fig.suptitle(title, fontsize=9)
    fig.savefig(path, bbox_inches="tight")
    return Path(path)
