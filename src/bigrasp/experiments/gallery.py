"""The ablation gallery (like the paper's ablation figure): one column per variant, one row per
test object, each cell the refined bimanual map B_r of that object under that variant."""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from bigrasp.viz._figure import VIEWS, new_figure, save
from bigrasp.viz.point_maps import _heat_panel


def _map_of(maps_dir: str | Path, oid: str, key: str) -> tuple[np.ndarray, np.ndarray]:
    with np.load(Path(maps_dir) / f"{oid}.npz") as z:
        return z["points"].astype(np.float64), z[key].astype(np.float64)  # (N, 3), (N,)


def save_variant_gallery(maps_dirs: Mapping[str, str | Path], ids: Sequence[str], path, key: str = "b_refined",
                         cell_in: float = 2.2) -> Path:
    """``maps_dirs``: ``{variant: folder of <id>.npz predictions}`` (from ``evaluate_records``);
    columns follow its order, rows follow ``ids``; ``key`` is the map drawn (B_r by default)."""
    if not maps_dirs or not ids:
        raise ValueError("save_variant_gallery needs at least one variant and one object")
    names = list(maps_dirs)
    fig = new_figure(cell_in * len(names), cell_in * len(ids) + 0.4)
    for r, oid in enumerate(ids):
        for c, name in enumerate(names):
            ax = fig.add_subplot(len(ids), len(names), r * len(names) + c + 1, projection="3d")
            if (Path(maps_dirs[name]) / f"{oid}.npz").is_file():
                pts, values = _map_of(maps_dirs[name], oid, key)
                _heat_panel(ax, pts, values, VIEWS[0], float(np.clip(3000.0 / max(len(pts), 1), 1.0, 8.0)))
            else:  # the prediction failed for this object (see experiments.core.evaluate_each)
                ax.set_axis_off()
                ax.text2D(0.5, 0.5, "no prediction", transform=ax.transAxes, ha="center", fontsize=8)
            if r == 0:
                ax.set_title(name, fontsize=10)
            if c == 0:
                ax.text2D(-0.05, 0.5, oid, transform=ax.transAxes, rotation=90, va="center", ha="right", fontsize=7)
    fig.suptitle(f"{key} per variant (same objects in every row)", fontsize=11)
    return save(fig, path)


def gallery_ids(objects: Sequence[tuple[str, str]], n: int = 4) -> list[str]:
    """Up to ``n`` object ids from ``(id, category)`` pairs, one per category first, in order."""
    picked, seen = [], set()
    for oid, cat in objects:
        if cat not in seen and len(picked) < n:
            picked.append(oid)
            seen.add(cat)
    for oid, _ in objects:
        if len(picked) >= n:
            break
        if oid not in picked:
            picked.append(oid)
    return picked
