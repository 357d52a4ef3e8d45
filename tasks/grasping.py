"""Prefect tasks of the grasp stage: one optimise-and-lift trial per (object, method), then the
paper's Table 1. Trials of different objects are independent tasks."""
from __future__ import annotations

import json
from collections import Counter
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
from prefect import get_run_logger, task
from prefect.artifacts import create_table_artifact
from prefect.exceptions import MissingContextError

from bigrasp.configs import from_mapping
from bigrasp.datasets import load_dataset
from bigrasp.errors import InputError
from bigrasp.grasp.outcome import outcome_text
from bigrasp.grasp.study import (TABLE1_NAMES, GraspStudyConfig, base_method, grasp_trial, strict_json,
                                 summarise_trials, table1, targets_for)
from bigrasp.reporting.lift_physics import (cross_sim_disagreements, lift_physics_markdown, lift_physics_metrics,
                                            save_lift_physics_picture)

from .caching import artifact_task

GRASP = ("bigrasp.grasp", "bigrasp.hands", "bigrasp.sim")


def study_config(grasp: dict) -> GraspStudyConfig:
    return from_mapping(GraspStudyConfig, {**grasp.get("study", {}), "mode": grasp.get("mode", "separate")},
                        "grasp.study")


@artifact_task("grasp-trial", *GRASP)
def grasp_trial_task(work: str, root: str, stamp: str, object_id: str, method: str, maps_dir: str,
                     grasp: dict) -> dict:
    cfg = study_config(grasp)
    rec = load_dataset(root).record(object_id)
    contacts = None
    if base_method(method) == "ours":
        with np.load(Path(maps_dir) / f"{object_id}.npz") as z:
            contacts = {"left": rec.points[z["left_idx"]], "right": rec.points[z["right_idx"]]}
    left, right = targets_for(method, rec, contacts, np.random.default_rng(cfg.seed), cfg)
    shown = method == "ours"          # the report shows only our grasps: render no others
    row = grasp_trial(rec, method, left, right, cfg, work_dir=work, picture=shown)
    if shown:
        row["picture"] = str(Path(work) / "grasp.png")           # the posed hands on the object, two views
        row["sim_picture"] = str(Path(work) / "sim.png")
    return row


def grasp_trials(cache: str, trials: list[tuple[str, str]], *, root: str, stamp: str, maps_dir: str,
                 grasp: dict, workers: int = 1) -> list[dict]:
    """``grasp_trial_task`` for every (object, method), in order; with ``workers`` > 1 that many run
    side by side in threads, torch on one thread (restored after).

    Why threads: the optimiser's small batched tensors keep two torch threads busy only part of the
    time, and the lift test, VHACD and the pictures are single-threaded. Measured on 2 cores, four
    trials: 36.5 s one after another (torch on 2 threads), 22.7 s two at a time, 25.0 s in two
    processes (spawn and imports included); the same lifts either way. The hand URDFs are written
    before the threads start, the VHACD cache is under a file lock, and each grasp picture is
    drawn on a matplotlib ``Figure`` of its own (``save_grasp_picture``), not through pyplot."""
    progress = _trial_progress(len(trials))

    def one(oid: str, method: str) -> dict:
        row = grasp_trial_task(cache, root=root, stamp=stamp, object_id=oid, method=method,
                               maps_dir=maps_dir, grasp=grasp)
        progress(row)
        return row

    if workers <= 1 or len(trials) <= 1:
        return [one(oid, m) for oid, m in trials]
    import contextvars
    from concurrent.futures import ThreadPoolExecutor

    import torch

    from bigrasp.grasp.study import hand_urdfs

    study = study_config(grasp)
    hand_urdfs(study.hand_cache_dir or Path(cache) / "grasp-trial" / "_hands")
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        with ThreadPoolExecutor(max_workers=workers) as pool:   # each call in a copy of the flow's context
            futures = [pool.submit(contextvars.copy_context().run, one, oid, m) for oid, m in trials]
            return [f.result() for f in futures]
    finally:
        torch.set_num_threads(before)


def trial_line(row: dict, k: int, total: int, lifted: int, done: int) -> str:
    """One progress line of the grasp stage: the k-th trial of ``total`` to finish, its outcome,
    and how many of that method's ``done`` trials so far have lifted."""
    secs = sum(float(row.get(key) or 0.0) for key in ("opt_s", "verify_s", "sim_s"))
    tally = f"; {row['method']} {lifted}/{done} lifted so far" if "success" in row else ""
    return f"grasp {k}/{total}: {row['method']} {row['object']} {outcome_text(row)} ({secs:.0f} s){tally}"


def _trial_progress(total: int):
    """A callback logging ``trial_line`` for each finished trial (thread-safe: trials may run side by side)."""
    import logging
    import threading

    try:
        logger = get_run_logger()
    except MissingContextError:   # outside a flow run (a plain call): the module's logger
        logger = logging.getLogger(__name__)
    lock, done, lifted = threading.Lock(), Counter(), Counter()     # per method

    def report(row: dict) -> None:
        method = row.get("method", "?")
        with lock:
            done[method] += 1
            lifted[method] += bool(row.get("success"))
            logger.info("%s", trial_line(row, done.total(), total, lifted[method], done[method]))

    return report


@task(name="grasp-table")
def grasp_table_task(rows: list[dict], out_dir: str) -> dict:
    from bigrasp.grasp.holdability import holdability_metrics
    from bigrasp.reporting.selection_power import selection_metrics
    from bigrasp.reporting.tables import to_markdown_table, write_table_csv
    from bigrasp.viz import save_grouped_bar_chart

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    pd.DataFrame(rows).to_csv(out / "grasp_trials.csv", index=False)
    summary = summarise_trials(rows)
    summary.to_csv(out / "grasp_summary.csv", index=False)
    metrics = {}
    for method, g in summary.groupby("method"):
        for _, r in g.iterrows():
            metrics[f"sim/{r['category']}/success_rate_{_name(method)}"] = float(r["success_rate"])
        metrics[f"sim/q1_{_name(method)}"] = float(g["q1"].mean())
        if "lift_rate" in g:   # with grasp.study.lift_repeats: the perturbed lifts' mean success
            metrics[f"sim/lift_rate_{_name(method)}"] = float(g["lift_rate"].mean())
    metrics.update(selection_metrics(rows, _name))   # does the choice predict the lift (AUC), Q1 > 0 shares
    metrics.update(holdability_metrics(rows, _name))  # targets that any grasp can hold with a digit's force
    physics = lift_physics_metrics(rows)
    for key, value in physics.items():     # per-method keys under the metric names of Table 1
        method = key.removeprefix("sim/push_success_rate_")
        metrics[f"sim/push_success_rate_{_name(method)}" if method != key else key] = value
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
        return result
    write_table_csv(t1, out / "table1.csv")
    md = to_markdown_table(t1, "{:.0%}") + "\n\n" + _uncertainty(rows, out, metrics)
    if physics_md:
        md += "\n\n" + physics_md
    (out / "table1.md").write_text(md + "\n")
    chart = save_grouped_bar_chart(t1.drop(columns=["mean"]), out / "table1.png",
                                   title="Grasp success rate (paper Table 1)", ylabel="success rate")
    for name, row in t1.iterrows():
        metrics[f"sim/success_rate_{_table1_key(name)}"] = float(row["mean"])
    create_table_artifact(key="bigrasp-table1", table=t1.reset_index().round(3).to_dict("records"),
                          description="grasp success rate per category (paper Table 1)")
    result.update({"table1_csv": str(out / "table1.csv"), "table1_png": str(chart), "markdown": md})
    return result


def _uncertainty(rows: list[dict], out: Path, metrics: dict) -> str:
    """Table 1's pooled rates with 95 % Wilson intervals and the paired exact test of ours against
    single-handed (``bigrasp.reporting.success_stats``): ``table1_intervals.csv``, metrics, markdown."""
    from bigrasp.reporting.success_stats import paired_comparison, success_markdown, success_summary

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


# Table 1 rows compared object by object (exact McNemar): the paper's two methods, the same two
# with the simulated check, and ours with against without it.
PAIRED_TESTS = (("ours", "single-handed"), ("ours + sim check", "single-handed + sim check"),
                ("ours + sim check", "ours"))


def _table1_key(row_name: str) -> str:
    """The metric suffix of a Table 1 row ("ours" -> bimanual, "single-handed" -> single): the
    row's method (``TABLE1_NAMES`` read backwards) under ``_name``."""
    method = {shown: m for m, shown in TABLE1_NAMES.items()}.get(row_name, row_name)
    return _name(method)


def _name(method: str) -> str:
    """The metric suffix of a method: ours -> bimanual, ours_checked -> bimanual_checked."""
    base = base_method(method)
    name = {"ours": "bimanual", "single": "single"}.get(base, base)
    return f"{name}_checked" if method != base else name


def simulator_mesh_path(out: Path, source: str | Path) -> Path:
    """Where `bigrasp predict --simulate` writes the repaired mesh (metres, z up) that the simulator
    loads: named as the input file, because the object's real mass is looked up by file stem (the
    YCB mass table, ``grasp.study.ycb_sources``). Under another name a scanned YCB object would be
    simulated at the uniform density's mass (the plate at 0.029 kg instead of 0.279, the wrench at
    0.010 instead of 0.252)."""
    return Path(out) / f"{Path(source).stem}.obj"


def predict_method(grasp: dict, simulate: bool) -> str:
    """The trial method of `bigrasp predict --grasp/--simulate`: "ours", or "ours_checked" (the grasp
    chosen by the simulated check, ``grasp.check``) when it simulates."""
    return "ours_checked" if simulate and grasp.get("check") else "ours"


def given_mass(path: Path, mass: float | None, simulate: bool) -> tuple[float | None, str]:
    """The mass a user gave for ``path``: (``--mass``, "user"), else (its ``<stem>.mass.txt`` sidecar,
    "sidecar"), else (None, "user"). The sidecar is read only for a lift test that ``--mass`` leaves
    to it; a malformed one is an ``InputError`` naming the file (it costs only this mesh)."""
    from bigrasp.grasp.masses import sidecar_mass

    if mass is not None:
        return float(mass), "user"
    if simulate:
        side = sidecar_mass(path)
        if side is not None:
            return side, "sidecar"
    return None, "user"


def density_mass_warning(path: Path, mesh_m: Path, extents, study: GraspStudyConfig) -> str | None:
    """``mass_plausibility`` of the simulator's density x volume mass, when no table has this mesh."""
    from bigrasp.grasp.masses import mass_plausibility, object_mass, sidecar_path
    from bigrasp.sim.object_body import prepare_object

    if object_mass(mesh_m, "unknown", study.masses, study.ycb_sources)[1] != "density":
        return None
    estimate = prepare_object(mesh_m, study.lift.object).mass   # the decomposition is cached for the trial
    return mass_plausibility(estimate, extents, sidecar=sidecar_path(path).name)


def predict_grasp_hook(cfg: dict, simulate: bool, mass: float | None = None):
    """For `bigrasp predict --grasp/--simulate`: both hands on the predicted contacts of a user's mesh.
    ``mass`` (kg, `--mass`) is every mesh's lift-test mass; else a mesh's ``<stem>.mass.txt`` sidecar's."""
    import logging

    study = study_config(cfg.get("grasp", {}))
    log = logging.getLogger(__name__)

    def after(path: Path, out: Path, ctx: dict) -> list[str]:
        loaded, sample, frame, pred = ctx["loaded"], ctx["sample"], ctx["frame"], ctx["prediction"]
        kg, kg_source = given_mass(path, mass, simulate)
        mesh_m = simulator_mesh_path(out, path)   # the repaired mesh in metres, z up: what the simulator loads
        loaded.mesh.export(mesh_m)
        rec = SimpleNamespace(id=path.stem, category="unknown", points=sample.points, normals=sample.normals,
                              labels=None, saliency=pred.s, center=frame.center, scale=frame.scale,
                              mesh_path=str(mesh_m), mass=kg, mass_source=kg_source)
        warning = density_mass_warning(path, mesh_m, loaded.mesh.extents, study) if simulate and kg is None else None
        if warning:
            log.warning("%s: %s", path, warning)
        c = pred.contacts
        method = predict_method(cfg.get("grasp", {}), simulate)
        row = grasp_trial(rec, method, sample.points[c.left_idx], sample.points[c.right_idx], study,
                          work_dir=out, picture=True, simulate=simulate)
        if warning:
            row["mass_warning"] = warning
        files = [str(out / "grasp.json")] + ([str(out / "sim.json")] if simulate else [])
        (out / "grasp_summary.json").write_text(json.dumps(strict_json(row), indent=2, default=str, allow_nan=False))
        return files

    return after
