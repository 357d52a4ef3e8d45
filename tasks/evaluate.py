"""Prefect tasks that evaluate a model set on the test split and write the report."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from prefect import get_run_logger

from bigrasp.datasets import load_dataset
from bigrasp.evaluation import evaluate_records
from bigrasp.experiments.summary import summarise_rows
from bigrasp.model_set import ModelSet

from .caching import artifact_task

EVAL = ("bigrasp.evaluation", "bigrasp.inference", "bigrasp.refinement", "bigrasp.contacts", "bigrasp.compute_device",
        "bigrasp.hand_contacts", "bigrasp.hand_patches", "bigrasp.nets.bcpn", "bigrasp.metrics", "bigrasp.model_set", "bigrasp.experiments.summary")


@artifact_task("evaluate", *EVAL)
def evaluate_task(work: str, root: str, stamp: str, test_ids: list[str], model_dir: str,
                  inference: dict, model_stamp: str = "", device: str = "cpu") -> dict:
    logger = get_run_logger()
    models = ModelSet.load(model_dir)
    recs = load_dataset(root).records_by_id(test_ids)
    rows = evaluate_records(models, recs, tau_c=float(inference.get("tau_c", 0.7)),
                            use_refinement=bool(inference.get("use_refinement", True)),
                            maps_dir=Path(work) / "maps",
                            progress=lambda k, n, oid: logger.info("evaluate %d/%d (%s)", k, n, oid)
                            if k == n or k % max(1, n // 10) == 0 else None, device=device)
    rows_csv = Path(work) / "objects.csv"
    pd.DataFrame(rows).to_csv(rows_csv, index=False)
    summary, per_cat, table = summarise_rows(rows)
    table_csv = Path(work) / "categories.csv"
    table.to_csv(table_csv)
    return {"objects_csv": str(rows_csv), "categories_csv": str(table_csv),
            "maps_dir": str(Path(work) / "maps"), "summary": summary, "per_category": per_cat}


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
