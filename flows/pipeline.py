"""`bigrasp run`, the main job: prepare → SSPN → CM → BSPN → BCPN → evaluate on the test split
(refinement, contacts, metrics, pictures) → report, as one Prefect flow and one MLflow run."""
from __future__ import annotations

from pathlib import Path

from prefect import flow

from bigrasp.paths import resolve_under_home
from bigrasp.tasks import evaluate as E
from bigrasp.tasks import grasping as G
from bigrasp.tasks import learning as L
from bigrasp.tasks.report import grasp_viewer_task, pipeline_report_task
from bigrasp.tasks.tracking import close_run, log_files, log_history, log_metrics, open_run, register_models

from .prepare import build_dataset, dataset_figures


@flow(name="bigrasp-run")
def pipeline_flow(cfg: dict, config_yaml: str = "") -> dict:
    run_id = open_run(cfg, config_yaml, cfg["tracking"]["pipeline_experiment"], "run",
                      tags={"flow": "run", "dataset": cfg["data"]["name"], "profile": cfg.get("profile_name", "")})
    status = "FAILED"
    try:
        out = resolve_under_home(cfg["out_dir"]) / "run" / f"{cfg['data']['name']}-{run_id[:8]}"
        cache = str(resolve_under_home(cfg["out_dir"]) / "cache")
        built = build_dataset(cfg)
        pictures = dataset_figures(cfg, built, out / "dataset")
        log_files(run_id, [built["manifest"]], "dataset")
        log_files(run_id, pictures, "pictures/dataset")
        models = L.train_models(cfg, built, cache)
        log_history(run_id, models["histories"])
        log_files(run_id, [models["model_dir"]], "model")
        test_ids = [s["id"] for s in built["specs"] if s["split"] == "test"]
        ev = L.evaluate(cfg, built, test_ids, models, cache)
        cats = {s["id"]: s["category"] for s in built["specs"]}
        pics = E.prediction_pictures_task(cache, maps_dir=ev["maps_dir"], ids=test_ids, categories=cats)
        grasp = grasp_stage(cfg, built, grasp_maps(cfg, built, ev, cache, models), cache, out / "grasp") \
            if cfg["grasp"]["enabled"] else {}
        metrics = {**ev["summary"], **grasp.get("metrics", {})}
        log_metrics(run_id, {**metrics, **ev["per_category"]})
        log_files(run_id, [v for k, v in grasp.items() if k.endswith(("_csv", "_png", "_html"))], "report/grasp")
        sections = [("Grasp success (paper Table 1)", grasp["markdown"])] if grasp.get("markdown") else []
        report = pipeline_report_task(str(out), "bigrasp run", metrics,
                                      ev["categories_csv"], ev["objects_csv"], pics, sections,
                                      grasp.get("pictures", {}))
        log_files(run_id, [ev["objects_csv"], ev["categories_csv"], report["markdown"], report["png"]], "report")
        log_files(run_id, pics, "pictures/predictions")
        version = register_models(run_id, "model")
        status = "FINISHED"
        return {"run_id": run_id, "report": report, "summary_metrics": ev["summary"], "model_version": version,
                "errors": built["errors"], "summary": _summary_lines(metrics, report, version)}
    finally:
        close_run(run_id, status)


def grasp_maps(cfg: dict, built: dict, ev: dict, cache: str, models: dict) -> dict:
    """The evaluation whose predicted contacts the grasp stage uses: the test split's (``ev``), or
    with ``grasp.split=val`` the same inference on the validation split (its own cached evaluation;
    its learning metrics are not the run's)."""
    split = cfg["grasp"].get("split", "test")
    if split == "test":
        return ev
    ids = [s["id"] for s in built["specs"] if s["split"] == split]
    return L.evaluate(cfg, built, ids, models, cache)


def grasp_stage(cfg: dict, built: dict, ev: dict, cache: str, out) -> dict:
    """Per category the first ``grasp.objects_per_category`` objects of ``grasp.split``, every method;
    an object whose prediction failed has no contacts to grasp (its error line is the evaluation's)."""
    g = cfg["grasp"]
    split = g.get("split", "test")
    failed = {r["object_id"] for r in ev["rows"] if r.get("failed")}
    chosen, per_cat = [], {}
    for s in built["specs"]:
        if s["split"] == split and s["id"] not in failed and per_cat.get(s["category"], 0) < int(g["objects_per_category"]):
            per_cat[s["category"]] = per_cat.get(s["category"], 0) + 1
            chosen.append(s["id"])
    rows = G.grasp_trials(cache, [(oid, m) for oid in chosen for m in g["methods"]], root=built["root"],
                          maps_dir=ev["maps_dir"], grasp=g,
                          workers=int(g.get("workers", 1)))
    table = G.grasp_table_task(rows, str(out))
    shown, seen, scenes = {}, set(), {}
    for r in rows:                     # one chosen grasp of ours per category: the hands, then the lift
        if r["method"] == "ours" and r.get("picture") and r["category"] not in seen:
            seen.add(r["category"])
            caption = f"{r['category']}: {r['object']} ({r['outcome']})"
            shown[caption] = [p for p in (r["picture"], r.get("sim_picture")) if p and Path(p).is_file()]
            scenes[caption] = str(Path(r["picture"]).with_name("scene.glb"))
    if table.get("lift_physics_png"):       # the lift trials' physics: penetration, grip, slip, tilt
        shown["lift physics of every trial"] = [table["lift_physics_png"]]
    viewer = grasp_viewer_task(str(out), scenes)
    if viewer:
        table = {**table, "viewer_html": viewer,
                 "markdown": table.get("markdown", "") + "\n\nThe same grasps in 3D, to turn and zoom: "
                                                         "[grasp/grasps.html](grasp/grasps.html)."}
    return {**table, "pictures": shown}


def _summary_lines(summary: dict, report: dict, version: str) -> list[str]:
    lines = [f"{k}: {v:.4f}" for k, v in sorted(summary.items()) if k.count("/") == 1]
    return lines + [f"report: {report['markdown']}", f"model: bigrasp version {version} (alias champion)"]
