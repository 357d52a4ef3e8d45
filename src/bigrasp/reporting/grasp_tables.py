"""The grasp stage's tables and metrics, written from its trial rows: every trial and the per-method
summary as CSV, the paper's Table 1 (CSV, markdown, bar chart) with 95 % Wilson intervals and the
paired exact (McNemar) tests, the lift-physics summary and the metrics logged with the run."""
from __future__ import annotations

from pathlib import Path

import pandas as pd

from bigrasp.errors import InputError
from bigrasp.grasp.holdability import holdability_metrics
from bigrasp.grasp.study import TABLE1_NAMES, base_method, summarise_trials, table1
from bigrasp.reporting.lift_physics import (cross_sim_disagreements, lift_physics_markdown, lift_physics_metrics,
                                            save_lift_physics_picture)
from bigrasp.reporting.selection_power import selection_metrics
from bigrasp.reporting.success_stats import paired_comparison, success_markdown, success_summary
from bigrasp.reporting.tables import to_markdown_table, write_table_csv

# Table 1 rows compared object by object (exact McNemar): the paper's two methods, the same two
# with the simulated check, and ours with against without it.
PAIRED_TESTS = (("ours", "single-handed"), ("ours + sim check", "single-handed + sim check"),
                ("ours + sim check", "ours"))


def write_grasp_tables(rows: list[dict], out_dir: str | Path) -> tuple[dict, pd.DataFrame | None]:
    """Writes the tables of ``rows`` into ``out_dir``; returns (the files written, ``metrics`` and
    Table 1's ``markdown``; Table 1 itself, None when no single/ours rows were run)."""
    from bigrasp.viz import save_grouped_bar_chart

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_csv(out / "grasp_trials.csv", index=False)
    summary = summarise_trials(rows)
    summary.to_csv(out / "grasp_summary.csv", index=False)
    metrics = {**_summary_metrics(summary), **_fresh_batch_metrics(rows)}
    metrics.update(selection_metrics(rows, metric_suffix))   # does the choice predict the lift (AUC), Q1 > 0 shares
    metrics.update(holdability_metrics(rows, metric_suffix))  # targets that any grasp can hold with a digit's force
    physics = lift_physics_metrics(rows)
    for key, value in physics.items():     # per-method keys under the metric names of Table 1
        method = key.removeprefix("sim/push_success_rate_")
        metrics[f"sim/push_success_rate_{metric_suffix(method)}" if method != key else key] = value
    result = {"trials_csv": str(out / "grasp_trials.csv"), "summary_csv": str(out / "grasp_summary.csv"),
              "metrics": metrics, "markdown": ""}
    picture = save_lift_physics_picture(rows, out / "lift_physics.png")
    if picture is not None:
        result["lift_physics_png"] = str(picture)
    disagreements = cross_sim_disagreements(rows)
    if any(r.get("sims_agree") is not None for r in rows):
        disagreements.to_csv(out / "cross_sim_disagreements.csv", index=False)
        result["cross_sim_csv"] = str(out / "cross_sim_disagreements.csv")
    physics_md = lift_physics_markdown(physics)
    try:
        t1 = table1(rows)
    except InputError:  # no single/ours rows (e.g. only planner baselines were asked for)
        return result, None
    write_table_csv(t1, out / "table1.csv")
    md = to_markdown_table(t1, "{:.0%}") + "\n\n" + _uncertainty(rows, out, metrics)
    if physics_md:
        md += "\n\n" + physics_md
    (out / "table1.md").write_text(md + "\n")
    chart = save_grouped_bar_chart(t1.drop(columns=["mean"]), out / "table1.png",
                                   title="Grasp success rate (paper Table 1)", ylabel="success rate")
    for name, row in t1.iterrows():
        metrics[f"sim/success_rate_{_table1_key(name)}"] = float(row["mean"])
    result.update({"table1_csv": str(out / "table1.csv"), "table1_png": str(chart), "markdown": md})
    return result, t1


def _summary_metrics(summary: pd.DataFrame) -> dict[str, float]:
    """Per method: each category's success rate, the mean Q1 and (with lift repeats) the mean lift rate."""
    metrics = {}
    for method, g in summary.groupby("method"):
        for _, r in g.iterrows():
            metrics[f"sim/{r['category']}/success_rate_{metric_suffix(method)}"] = float(r["success_rate"])
        metrics[f"sim/q1_{metric_suffix(method)}"] = float(g["q1"].mean())
        if "lift_rate" in g:   # with grasp.study.lift_repeats: the perturbed lifts' mean success
            metrics[f"sim/lift_rate_{metric_suffix(method)}"] = float(g["lift_rate"].mean())
    return metrics


def _fresh_batch_metrics(rows: list[dict]) -> dict[str, float]:
    """Per method, the share of its trials that ran fresh optimiser batches (a row's ``batches`` > 1:
    ``grasp.study.opposed_retries`` or ``grip_retries``); methods whose rows have no count get none."""
    metrics = {}
    for method in sorted({r["method"] for r in rows}):
        counts = [r["batches"] for r in rows if r["method"] == method and pd.notna(r.get("batches"))]
        if counts:
            metrics[f"sim/fresh_batch_share_{metric_suffix(method)}"] = sum(c > 1 for c in counts) / len(counts)
    return metrics


def _uncertainty(rows: list[dict], out: Path, metrics: dict) -> str:
    """Table 1's pooled rates with 95 % Wilson intervals and the paired exact test of ours against
    single-handed (``bigrasp.reporting.success_stats``): ``table1_intervals.csv``, metrics, markdown."""
    picked = [{"method": TABLE1_NAMES[r["method"]], "object": r["object"], "success": r["success"]}
              for r in rows if r["method"] in TABLE1_NAMES]
    summary = success_summary(picked)
    summary.to_csv(out / "table1_intervals.csv")
    for name, r in summary.iterrows():
        key = _table1_key(name)
        metrics.update({f"sim/success_ci_low_{key}": float(r["ci_low"]), f"sim/success_ci_high_{key}": float(r["ci_high"])})
    paired = []
    for a, b in PAIRED_TESTS:   # each pair of Table 1 rows that was run on the same objects
        if {a, b} <= set(summary.index):
            paired.append(paired_comparison(picked, a, b))
            metrics[f"sim/mcnemar_p_{_table1_key(a)}_vs_{_table1_key(b)}"] = paired[-1]["mcnemar_p"]
    return success_markdown(summary, paired)


def _table1_key(row_name: str) -> str:
    """The metric suffix of a Table 1 row ("ours" -> bimanual, "single-handed" -> single): the
    row's method (``TABLE1_NAMES`` read backwards) under ``metric_suffix``."""
    method = {shown: m for m, shown in TABLE1_NAMES.items()}.get(row_name, row_name)
    return metric_suffix(method)


def metric_suffix(method: str) -> str:
    """The metric suffix of a method: ours -> bimanual, ours_checked -> bimanual_checked."""
    base = base_method(method)
    name = {"ours": "bimanual", "single": "single"}.get(base, base)
    return f"{name}_checked" if method != base else name
