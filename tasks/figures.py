"""Prefect tasks that draw the dataset's pictures: the gallery, per-object maps, coverage chart."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from prefect import task

from bigrasp.datasets import load_dataset
from bigrasp.datasets.stages import load_stage_mesh
from bigrasp.objects.parts import PartMesh

from .caching import INPUTS, TASK_SOURCE


@task(name="gallery", cache_policy=INPUTS + TASK_SOURCE, persist_result=True)
def gallery(root: str, out_dir: str, per_category: int = 4, manifest_stamp: str = "") -> list[str]:
    from bigrasp.viz import save_category_picture, save_gallery

    ds = load_dataset(root)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    by_cat: dict[str, list[PartMesh]] = {}
    for _, row in ds.manifest.iterrows():
        if len(by_cat.setdefault(row["category"], [])) >= per_category:
            continue
        mesh, parts = load_stage_mesh(Path(root), row["id"])
        by_cat[row["category"]].append(PartMesh(mesh, parts, row["category"], int(row["seed"]), row["id"]))
    paths = [str(save_gallery(by_cat, out / "gallery.png"))]
    for cat, objs in by_cat.items():
        paths.append(str(save_category_picture(cat, objs, out / f"gallery_{cat}.png")))
    return paths


@task(name="object-pictures", cache_policy=INPUTS + TASK_SOURCE, persist_result=True)
def object_pictures(root: str, out_dir: str, per_category: int = 2, manifest_stamp: str = "") -> list[str]:
    from bigrasp.viz import save_saliency_picture

    ds = load_dataset(root)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths, count = [], {}
    for oid, cat in zip(ds.manifest["id"], ds.manifest["category"]):
        if count.get(cat, 0) >= per_category:
            continue
        count[cat] = count.get(cat, 0) + 1
        rec = ds.record(oid)
        paths.append(str(save_saliency_picture(rec.points, rec.saliency, rec.labels,
                                               out / f"{oid}_annotation.png", title=f"{oid} ({cat})")))
    return paths


@task(name="grasp-coverage", cache_policy=INPUTS + TASK_SOURCE, persist_result=True)
def grasp_coverage(root: str, out_dir: str, manifest_stamp: str = "") -> dict:
    from bigrasp.annotation.coverage import coverage_table
    from bigrasp.viz import save_bar_chart

    ds = load_dataset(root)
    recs = [r for r in ds.records() if (r.labels > 0).any() and np.ptp(r.saliency) > 0]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if not recs:
        return {"csv": None, "chart": None, "table": {}}
    table = coverage_table(recs)
    csv = out / "grasp_coverage.csv"
    table.to_csv(csv)
    chart = save_bar_chart(table["mean"], out / "grasp_coverage.png",
                           "Single-hand grasp positions covered by bimanual ones", "coverage")
    return {"csv": str(csv), "chart": str(chart), "table": {k: float(v) for k, v in table["mean"].items()}}
