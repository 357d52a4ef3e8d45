"""Prefect tasks that write reports (markdown + PNG, HTML) and publish them as Prefect artifacts."""
from __future__ import annotations

from pathlib import Path

import pandas as pd
from prefect import task
from prefect.artifacts import create_markdown_artifact, create_table_artifact

from bigrasp.reporting.markdown import write_pipeline_report

SUMMARY_KEYS = ("bcacr", "bcacr_before_refinement", "precision", "recall", "iou", "balance_before",
                "balance_distance", "balance_ok", "balance_pair", "balance_pair_ok", "refine_iterations")


# the rates in [0, 1] the overview charts per category (balance distances and counts have other units)
CHART_KEYS = ("bcacr", "precision", "recall", "iou", "balance_ok", "balance_pair_ok")


@task(name="pipeline-report")
def pipeline_report_task(out_dir: str, title: str, summary: dict, categories_csv: str, objects_csv: str,
                         pictures: list[str], sections: list | None = None,
                         extra_pictures: dict | None = None) -> dict:
    table = pd.read_csv(categories_csv, index_col=0)
    cols = [c for c in ("n_objects", *SUMMARY_KEYS) if c in table.columns]
    rows = pd.read_csv(objects_csv)
    obj_cols = [c for c in ("id", "category", "bcacr", "iou", "balance_before", "balance_distance",
                            "balance_pair", "refine_iterations", "refine_reached") if c in rows.columns]
    by_obj: dict[str, list[Path]] = {}
    for p in pictures:
        by_obj.setdefault(Path(p).stem.replace("_maps", ""), []).append(Path(p))
    for caption, paths in (extra_pictures or {}).items():
        by_obj[caption] = [Path(p) for p in paths if Path(p).is_file()]
    md = write_pipeline_report(Path(out_dir), title=title, summary=summary, category_table=table[cols],
                               object_rows=rows[obj_cols].to_dict("records"), pictures=by_obj,
                               sections=[tuple(s) for s in (sections or [])],
                               chart_columns=[c for c in CHART_KEYS if c in cols])
    create_markdown_artifact(key="bigrasp-report", markdown=Path(md).read_text(),
                             description=f"{title}: per-category metrics")
    create_table_artifact(key="bigrasp-categories", table=table[cols].reset_index().round(4).to_dict("records"),
                          description="per-category metrics on the test split")
    return {"markdown": str(md), "png": str(Path(md).with_name("report.png"))}


@task(name="grasp-viewer")
def grasp_viewer_task(out_dir: str, scenes: dict[str, str]) -> str | None:
    """``grasps.html`` in ``out_dir``: an interactive 3D view of each scene (caption -> scene.glb);
    None when there is none to show."""
    from bigrasp.reporting.scene_view import write_scene_viewer
    present = {caption: glb for caption, glb in scenes.items() if Path(glb).is_file()}
    if not present:
        return None
    return str(write_scene_viewer(Path(out_dir) / "grasps.html", present, title="bigrasp run: chosen grasps"))

