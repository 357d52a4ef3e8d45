"""A picture of both hands (capsules as thick lines, the palm box as its outline, contact candidates as dots)."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402

from bigrasp.hands.kinematics import TorchHand  # noqa: E402
from bigrasp.hands.model import build_hand  # noqa: E402

_BOX_EDGES = [(0, 1), (1, 3), (3, 2), (2, 0), (4, 5), (5, 7), (7, 6), (6, 4), (0, 4), (1, 5), (2, 6), (3, 7)]


def _box_corners(center: np.ndarray, half: np.ndarray) -> np.ndarray:
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return center + signs * half


def draw_hand(ax, side: str, joints: np.ndarray | None = None, position=(0.0, 0.0, 0.0),
              rotation: np.ndarray | None = None, color: str = "tab:blue") -> None:
    """Draw one hand posed by (position, rotation (3, 3), joints) on a 3-D matplotlib axis."""
    model = build_hand(side)
    hand = TorchHand(model, torch.float64)
    q = np.zeros(len(model.joints)) if joints is None else np.asarray(joints, float)
    rot = np.eye(3) if rotation is None else np.asarray(rotation, float)
    with torch.no_grad():
        frames = hand.fk(torch.tensor(np.asarray(position, float)[None]), torch.tensor(rot[None]),
                         torch.tensor(q[None]))
        p0, p1 = (t[0].numpy() for t in hand.capsules(frames))
        cand = hand.candidates(frames)[0][0].numpy()
    for a, b, r in zip(p0, p1, model.capsules):
        ax.plot(*np.stack([a, b]).T, color=color, lw=r.radius * 900, solid_capstyle="round", alpha=0.8)
    corners = _box_corners(model.palm_box_center, model.palm_half_extents) @ rot.T + np.asarray(position)
    for i, j in _BOX_EDGES:
        ax.plot(*corners[[i, j]].T, color=color, lw=1.5)
    ax.scatter(*cand.T, color="red", s=10)


def _equal_axes(ax, lo, hi) -> None:
    ax.set_xlim(lo[0], hi[0]), ax.set_ylim(lo[1], hi[1]), ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(tuple(hi - lo))


def save_hands_picture(path: str | Path) -> Path:
    """Both hands seen from the palm side, at rest (top) and half-closed (bottom)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig = plt.figure(figsize=(10, 9))
    lo, hi = np.array([-0.02, -0.13, -0.06]), np.array([0.2, 0.13, 0.08])
    for row, closure in enumerate((0.0, 0.6)):
        for col, (side, color) in enumerate((("left", "tab:orange"), ("right", "tab:blue"))):
            model = build_hand(side)
            q = np.clip(closure * np.asarray([0.0 if j.name.endswith("_abd") else 1.0 for j in model.joints]),
                        model.lower, model.upper)
            ax = fig.add_subplot(2, 2, 2 * row + col + 1, projection="3d")
            draw_hand(ax, side, joints=q, color=color)
            _equal_axes(ax, lo, hi)
            ax.view_init(elev=90, azim=-90)
            ax.set_title(f"{side}, flexion {closure:.1f} rad, palm +z to viewer")
            ax.set_xlabel("x (m)"), ax.set_ylabel("y (m)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def save_grasp_picture(path: str | Path, points: np.ndarray, grasps, targets=(), title: str = "") -> Path:
    """Object samples (grey), target contacts (green) and posed ``HandGrasp`` hands, two views.

    Drawn on a ``Figure`` of its own, not through pyplot's global state, so grasp trials running
    in threads (``bigrasp.tasks.grasping.grasp_trials``) can draw at the same time."""
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d import Axes3D  # noqa: F401  (registers the 3d projection)
    from scipy.spatial.transform import Rotation

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    pts = np.asarray(points, float)
    fig = Figure(figsize=(12, 6))
    colors = {"left": "tab:orange", "right": "tab:blue"}
    for k, (elev, azim) in enumerate(((20, -60), (80, -90))):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        ax.scatter(*pts.T, s=2, color="0.6", alpha=0.4)
        for t in targets:
            ax.scatter(*np.asarray(t).T, s=12, color="green")
        for g in grasps:
            draw_hand(ax, g.side, g.joints, g.position, Rotation.from_quat(g.quaternion).as_matrix(), colors[g.side])
        lo, hi = pts.min(0) - 0.15, pts.max(0) + 0.15
        _equal_axes(ax, lo, hi)
        ax.view_init(elev=elev, azim=azim)
        ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    return path
