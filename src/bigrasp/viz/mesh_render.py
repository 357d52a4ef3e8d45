"""Pictures of part-labelled meshes: one shaded object, a per-category row, a multi-category gallery."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.colors import to_rgb
from matplotlib.patches import Patch
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from bigrasp.objects.parts import PART_NAMES, PartMesh
from bigrasp.viz._figure import clean_axes, equal_aspect, new_figure, save

PART_COLORS: dict[str, str] = {
    "body": "#8fa9c9", "handle": "#e07b39", "spout": "#4daf4a", "rim": "#f2c12e", "lid": "#9467bd",
    "knob": "#d62728", "head": "#8c564b", "neck": "#17becf", "base": "#555555", "flange": "#e377c2",
}
UNKNOWN_COLOR = "#cccccc"
LIGHT = np.array([0.4, -0.5, 0.77])  # fixed light direction (world frame)
MAX_FACES = 20000


def _face_colors(part_mesh: PartMesh, idx: np.ndarray) -> np.ndarray:
    """Part colour times a Lambert term (ambient 0.35 + diffuse 0.65 * max(n.l, 0)) per face."""
    base = np.array([to_rgb(PART_COLORS.get(PART_NAMES[p], UNKNOWN_COLOR)) if p >= 0 else to_rgb(UNKNOWN_COLOR)
                     for p in range(-1, len(PART_NAMES))])  # (P+1, 3), row 0 = unknown
    normals = part_mesh.mesh.face_normals[idx]  # (F, 3)
    lambert = np.clip(normals @ (LIGHT / np.linalg.norm(LIGHT)), 0.0, 1.0)
    shade = 0.35 + 0.65 * lambert
    return np.clip(base[part_mesh.face_parts[idx] + 1] * shade[:, None], 0.0, 1.0)


def render_part_mesh(part_mesh: PartMesh, ax, elev: float = 25.0, azim: float = -60.0,
                     max_faces: int = MAX_FACES, seed: int = 0) -> Poly3DCollection:
    """Draw ``part_mesh`` on a 3-D axis, shaded and coloured by part, with equal aspect.

    Meshes with more than ``max_faces`` faces are drawn from a random face subset for speed.
    """
    n = len(part_mesh.mesh.faces)
    idx = np.arange(n)
    if n > max_faces:
        idx = np.sort(np.random.default_rng(seed).choice(n, max_faces, replace=False))
    tris = part_mesh.mesh.triangles[idx]  # (F, 3, 3)
    colors = _face_colors(part_mesh, idx)
    coll = Poly3DCollection(tris, facecolors=colors, edgecolors=colors, linewidths=0.2)  # edges hide seams
    ax.add_collection3d(coll)
    equal_aspect(ax, part_mesh.mesh.vertices)
    ax.view_init(elev=elev, azim=azim)
    clean_axes(ax)
    return coll


def _legend_handles(objects: list[PartMesh]) -> list[Patch]:
    present = sorted({p for o in objects for p in np.unique(o.face_parts) if p >= 0})
    return [Patch(color=PART_COLORS[PART_NAMES[p]], label=PART_NAMES[p]) for p in present]


def _size_label(pm: PartMesh) -> str:
    ext = pm.mesh.extents * 100.0
    return f"{pm.name}\n{ext[0]:.0f}x{ext[1]:.0f}x{ext[2]:.0f} cm"


def save_gallery(objects_by_category: dict[str, list[PartMesh]], path, cell_in: float = 2.4) -> Path:
    """One row per category, one column per object (shaded by part), row titles and a part legend."""
    cats = [c for c, objs in objects_by_category.items() if objs]
    if not cats:
        raise ValueError("save_gallery needs at least one non-empty category")
    cols = max(len(objects_by_category[c]) for c in cats)
    fig = new_figure(cell_in * cols + 1.2, cell_in * len(cats) + 0.6)
    for r, cat in enumerate(cats):
        for c, pm in enumerate(objects_by_category[cat]):
            ax = fig.add_subplot(len(cats), cols, r * cols + c + 1, projection="3d")
            render_part_mesh(pm, ax)
            ax.set_title(_size_label(pm), fontsize=7)
            if c == 0:
                ax.text2D(-0.08, 0.5, cat, transform=ax.transAxes, rotation=90, va="center", ha="center",
                          fontsize=12, fontweight="bold")
    everything = [pm for c in cats for pm in objects_by_category[c]]
    fig.legend(handles=_legend_handles(everything), loc="lower center", ncol=10, fontsize=9, frameon=False)
    fig.subplots_adjust(left=0.04, right=0.99, top=0.97, bottom=0.04, wspace=0.02, hspace=0.12)
    return save(fig, path)


def save_category_picture(category: str, objects: list[PartMesh], path, per_row: int = 5) -> Path:
    """A grid of one category's objects (``per_row`` per row) with a title and a part legend."""
    if not objects:
        raise ValueError(f"save_category_picture({category!r}) got no objects")
    rows = int(np.ceil(len(objects) / per_row))
    cols = min(per_row, len(objects))
    fig = new_figure(2.6 * cols, 2.6 * rows + 0.8)
    for i, pm in enumerate(objects):
        ax = fig.add_subplot(rows, cols, i + 1, projection="3d")
        render_part_mesh(pm, ax)
        ax.set_title(_size_label(pm), fontsize=8)
    fig.suptitle(f"{category}: {len(objects)} objects", fontsize=13, fontweight="bold")
    fig.legend(handles=_legend_handles(objects), loc="lower center", ncol=10, fontsize=9, frameon=False)
    fig.subplots_adjust(left=0.01, right=0.99, top=0.9, bottom=0.08, wspace=0.02, hspace=0.15)
    return save(fig, path)
