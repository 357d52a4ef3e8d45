"""Headless figure plumbing shared by the picture functions (Agg canvas, no pyplot, no display)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d import Axes3D  # noqa: F401  (registers the "3d" projection)

VIEWS: tuple[tuple[float, float], ...] = ((25.0, 45.0), (25.0, 225.0))  # (elevation, azimuth) in degrees
RIGHT_COLOR = "#1f3fff"  # right hand, label 1
LEFT_COLOR = "#e8151b"   # left hand, label 2
OTHER_COLOR = "#b4b4b4"  # neither hand, label 0


def new_figure(width_in: float, height_in: float) -> Figure:
    """A figure bound to an Agg canvas, independent of any global matplotlib backend."""
    fig = Figure(figsize=(width_in, height_in), dpi=100)
    FigureCanvasAgg(fig)
    return fig


def save(fig: Figure, path) -> Path:
    """Write ``fig`` as PNG, creating parent folders, and return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format="png", dpi=100, bbox_inches="tight", facecolor="white")
    return path


def equal_aspect(ax, points: np.ndarray) -> None:
    """Set 3-D limits to the points' bounding box with equal scale on all axes."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    span = np.maximum(hi - lo, 1e-3 * max(float((hi - lo).max()), 1e-9))
    ax.set_xlim(lo[0], lo[0] + span[0])
    ax.set_ylim(lo[1], lo[1] + span[1])
    ax.set_zlim(lo[2], lo[2] + span[2])
    ax.set_box_aspect(tuple(span))


def clean_axes(ax) -> None:
    """Hide 3-D panes, grid and ticks so the object reads clearly."""
    ax.set_axis_off()
