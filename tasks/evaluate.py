"""The Prefect task that draws the predicted maps of the evaluated objects (the evaluation itself
is a stage of the learning graph: ``bigrasp.tasks.learning.evaluate``)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .caching import artifact_task


@artifact_task("prediction-pictures", "bigrasp.viz")
def prediction_pictures_task(work: str, maps_dir: str, ids: list[str], per_category: int = 2,
                             categories: dict | None = None) -> list[str]:
    from bigrasp.viz import save_maps_picture

    counts: dict[str, int] = {}
    paths = []
    for oid in ids:
        cat = (categories or {}).get(oid, "")
        if counts.get(cat, 0) >= per_category:
            continue
        counts[cat] = counts.get(cat, 0) + 1
        with np.load(Path(maps_dir) / f"{oid}.npz") as z:
            pts, lab = z["points"], z["labels_gt"]
            contacts = {"left": pts[z["left_idx"]], "right": pts[z["right_idx"]]}
            maps = {"S": z["s"], "B": z["b"], "B_r": z["b_refined"]}
        paths.append(str(save_maps_picture(pts, maps, lab, Path(work) / f"{oid}_maps.png",
                                           contacts=contacts, title=f"{oid} ({cat})")))
    return paths
