"""Pictures of per-point maps on a point cloud: saliency heat maps, bimanual labels, contact points.

Every panel is drawn from two views (azimuth 45 and 225 degrees) so both sides of the object show.
Label colours: right hand (1) blue, left hand (2) red, others (0) grey.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.lines import Line2D

from bigrasp.viz._figure import LEFT_COLOR, OTHER_COLOR, RIGHT_COLOR, VIEWS, clean_axes, equal_aspect, new_figure, save

LABEL_COLORS = {0: OTHER_COLOR, 1: RIGHT_COLOR, 2: LEFT_COLOR}
LABEL_NAMES = {0: "other", 1: "right hand", 2: "left hand"}


def _check(points: np.ndarray, values: np.ndarray, what: str) -> None:
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points must be (N, 3), got {points.shape}")
    if values.shape != (len(points),):
        raise ValueError(f"{what} must be ({len(points)},), got {values.shape}")


def _heat_panel(ax, points: np.ndarray, values: np.ndarray, view, size: float):
    order = np.argsort(values)  # hot points drawn last, on top
    sc = ax.scatter(points[order, 0], points[order, 1], points[order, 2], c=values[order], cmap="inferno",
                    s=size, depthshade=False, linewidths=0, vmin=float(values.min()), vmax=float(values.max()) + 1e-12)
    equal_aspect(ax, points)
    ax.view_init(elev=view[0], azim=view[1])
    clean_axes(ax)
    return sc


def _label_panel(ax, points: np.ndarray, labels: np.ndarray, view, size: float) -> None:
    for lab in (0, 1, 2):  # others first so hands stay visible
        m = labels == lab
        if m.any():
            ax.scatter(points[m, 0], points[m, 1], points[m, 2], c=LABEL_COLORS[lab], s=size * (0.6 if lab == 0 else 1.6),
                       depthshade=False, linewidths=0, alpha=0.5 if lab == 0 else 1.0)
    equal_aspect(ax, points)
    ax.view_init(elev=view[0], azim=view[1])
    clean_axes(ax)


def _contacts(ax, contacts: dict | None) -> None:
    for side, color in (("right", RIGHT_COLOR), ("left", LEFT_COLOR)):
        if contacts and side in contacts and len(contacts[side]):
            c = np.asarray(contacts[side], dtype=np.float64).reshape(-1, 3)
            ax.scatter(c[:, 0], c[:, 1], c[:, 2], c=color, s=120, marker="*", edgecolors="black", linewidths=0.8,
                       depthshade=False)


def _label_legend(fig) -> None:
    handles = [Line2D([], [], marker="o", ls="", color=LABEL_COLORS[k], markersize=8, label=LABEL_NAMES[k])
               for k in (1, 2, 0)]
    fig.legend(handles=handles, loc="lower center", ncol=3, frameon=False, fontsize=10)


def save_maps_picture(points: np.ndarray, maps: dict[str, np.ndarray], labels: np.ndarray | None, path,
                      contacts: dict | None = None, title: str = "") -> Path:
    """Columns: each named map as a heat map (own colour bar), then the bimanual labels; rows: two views.

    ``contacts`` (optional) ``{"left": (k, 3), "right": (k, 3)}`` are drawn as large stars on every panel.
    """
    points = np.asarray(points, dtype=np.float64)  # (N, 3)
    maps = {k: np.asarray(v, dtype=np.float64) for k, v in maps.items()}
    for name, v in maps.items():
        _check(points, v, name)
    if labels is not None:
        labels = np.asarray(labels).astype(np.int64)
        _check(points, labels, "labels")
    ncols = len(maps) + (labels is not None)
    if ncols == 0:
        raise ValueError("nothing to draw: no maps and no labels")
    size = float(np.clip(6000.0 / max(len(points), 1), 1.5, 12.0))
    fig = new_figure(3.6 * ncols + 0.6, 7.4)
    for r, view in enumerate(VIEWS):
        for c, (name, v) in enumerate(maps.items()):
            ax = fig.add_subplot(2, ncols, r * ncols + c + 1, projection="3d")
            sc = _heat_panel(ax, points, v, view, size)
            _contacts(ax, contacts)
            ax.set_title(f"{name}  (azim {view[1]:.0f}°)", fontsize=10)
            fig.colorbar(sc, ax=ax, shrink=0.6, pad=0.02)
        if labels is not None:
            ax = fig.add_subplot(2, ncols, r * ncols + ncols, projection="3d")
            _label_panel(ax, points, labels, view, size)
            _contacts(ax, contacts)
            ax.set_title(f"bimanual labels  (azim {view[1]:.0f}°)", fontsize=10)
    if labels is not None:
        _label_legend(fig)
    if title:
        fig.suptitle(title, fontsize=13, fontweight="bold")
    fig.subplots_adjust(left=0.01, right=0.97, top=0.9 if title else 0.95, bottom=0.07, wspace=0.05, hspace=0.1)
    return save(fig, path)


def save_saliency_picture(points: np.ndarray, saliency: np.ndarray, labels: np.ndarray, path, title: str = "") -> Path:
    """Left: single-hand saliency heat map with colour bar; right: bimanual labels; from two views."""
    return save_maps_picture(points, {"saliency": saliency}, labels, path, title=title)
