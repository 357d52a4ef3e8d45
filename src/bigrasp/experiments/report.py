"""The ablation/study outputs: per-run rows → mean ± std table (CSV, markdown), per-category table,
BCACR bar chart, the variant gallery and a self-contained HTML report."""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from bigrasp.experiments.gallery import save_variant_gallery
from bigrasp.reporting import ablation_table, mean_std_display, to_markdown_table, write_html_report, write_table_csv
from bigrasp.viz import save_bar_chart, save_maps_picture

# balance_ok_rate: the output contacts within w_r; balance_pair_ok_rate: the refinement's pair
METRICS = ("bcacr", "precision", "recall", "iou", "balance_distance", "balance_ok_rate", "balance_pair_ok_rate",
           "bcacr_before_refinement", "failed")


def result_rows(results: Sequence[dict], name_key: str = "variant") -> list[dict]:
    """One row per (variant, seed): the overall ``test/<m>`` metrics without the prefix."""
    rows = []
    for r in results:
        row = {"variant": r[name_key], "seed": r["seed"]}
        row.update({m: r["summary"].get(f"test/{m}", float("nan")) for m in METRICS})
        rows.append(row)
    return rows


def category_means(results: Sequence[dict], name_key: str = "variant", metric: str = "bcacr") -> pd.DataFrame:
    """Mean over seeds of ``test/<category>/<metric>``: rows variants, columns categories."""
    recs = [{"variant": r[name_key], **{k.split("/")[1]: v for k, v in r["per_category"].items()
                                        if k.endswith(f"/{metric}")}} for r in results]
    table = pd.DataFrame(recs).groupby("variant", sort=False).mean()
    table.index.name = "variant"
    return table


def write_study_outputs(results: Sequence[dict], out_dir, *, title: str, gallery_ids: Sequence[str],
                        name_key: str = "variant", notes: str = "") -> dict:
    """Every output file of an ablation or study; returns their paths and the tables."""
    out = Path(out_dir)
    table = ablation_table(result_rows(results, name_key), metrics=list(METRICS))
    shown = mean_std_display(table)
    cats = category_means(results, name_key)
    md = out / "ablation.md"
    md.parent.mkdir(parents=True, exist_ok=True)
    md.write_text(f"# {title}\n\n{to_markdown_table(shown)}\n## BCACR per category (mean over seeds)\n\n"
                  f"{to_markdown_table(cats)}")
    chart = save_bar_chart(table["bcacr_mean"], out / "bcacr.png", title="BCACR per variant (mean over seeds)",
                           ylabel="BCACR", value_format="{:.3f}")
    first = _first_seed(results, name_key)
    grid = save_variant_gallery({n: r["maps_dir"] for n, r in first.items()}, gallery_ids, out / "gallery.png")
    thumbs = _thumbnails(first, gallery_ids[0], out / "maps") if gallery_ids else []
    html = write_html_report(out / "report.html", title=title,
                             tables={"Mean ± std over seeds": shown, "BCACR per category": cats},
                             charts={"BCACR per variant": chart, "Gallery: B_r per variant": grid},
                             gallery=thumbs, notes=notes)
    return {"table": table, "display": shown, "categories": cats, "csv": str(write_table_csv(table, out / "ablation.csv")),
            "markdown": str(md), "chart": str(chart), "gallery": str(grid), "html": str(html),
            "rows_csv": str(write_table_csv(pd.DataFrame(result_rows(results, name_key)), out / "runs.csv", index=False))}


def _first_seed(results: Sequence[dict], name_key: str) -> dict[str, dict]:
    first: dict[str, dict] = {}
    for r in sorted(results, key=lambda r: r["seed"]):
        first.setdefault(r[name_key], r)
    return first


def _thumbnails(first: dict[str, dict], oid: str, folder: Path) -> list[tuple[str, Path]]:
    import numpy as np

    thumbs = []
    for name, r in first.items():
        if not (Path(r["maps_dir"]) / f"{oid}.npz").is_file():
            continue
        with np.load(Path(r["maps_dir"]) / f"{oid}.npz") as z:
            maps = {"S": z["s"], "B": z["b"], "B_r": z["b_refined"]}
            pic = save_maps_picture(z["points"], maps, z["labels_gt"], folder / f"{name}_{oid}.png",
                                    title=f"{name}: {oid}")
        thumbs.append((f"{name}: {oid}", pic))
    return thumbs
