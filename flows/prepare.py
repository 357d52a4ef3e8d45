"""`bigrasp prepare`: build a dataset (the embedded default or a user's meshes), with pictures,
as one Prefect flow and one MLflow run."""
from __future__ import annotations

from pathlib import Path

from prefect import flow

from bigrasp.file_lock import locked
from bigrasp.paths import resolve_under_home
from bigrasp.tasks import figures, prepare as t
from bigrasp.tasks.tracking import close_run, log_files, log_metrics, open_run


def build_dataset(cfg: dict) -> dict:
    """The dataset stages, wired; returns the root, the surviving specs and per-input errors.
    Commands building the same dataset at once take turns (a lock in ``.locks/`` beside its
    folder): the second finds the first's files and computes nothing."""
    data, seed = cfg["data"], int(cfg["seed"])
    planned = t.plan_dataset(data, seed)
    root = Path(planned["root"])
    with locked(root.parent / ".locks" / f"{root.name}.lock"):
        return _build(cfg, planned)


def _build(cfg: dict, planned: dict) -> dict:
    data = cfg["data"]
    root, specs = planned["root"], planned["specs"]
    errors: list = []
    spearman: dict = {}
    meshes = t.make_meshes(root, specs, data)
    errors += meshes["errors"]
    specs = [s for s in specs if s["id"] in meshes["info"]]
    w, upstream = int(data["workers"]), meshes.get("stage_key", "")
    # each stage reads the one before's files: its key carries that stage's key (``file_task``)
    for step in (lambda sp, up: t.sample_surfaces(root, sp, int(data["n_points"]), w, upstream=up),
                 lambda sp, up: t.single_hand_saliency(root, sp, cfg["crowd"], w, upstream=up),
                 lambda sp, up: t.bimanual_annotation(root, sp, cfg["bimanual"], bool(data["disturbed"]), w,
                                                      upstream=up)):
        res = step(specs, upstream) if specs else {"errors": []}
        upstream = res.get("stage_key", upstream)
        spearman.update(res.get("spearman", {}))
        failed = {e["id"] for e in res["errors"]}
        errors += res["errors"]
        specs = [s for s in specs if s["id"] not in failed]
    written = t.write_dataset(root, specs, meshes["info"], upstream=upstream) if specs else {}
    return {"root": root, "specs": specs, "errors": errors, "spearman": spearman, **written}


def dataset_figures(cfg: dict, built: dict, out_dir: Path) -> list[str]:
    stamp = built.get("stamp", "")
    paths = figures.gallery(built["root"], str(out_dir), manifest_stamp=stamp)
    paths += figures.object_pictures(built["root"], str(out_dir), manifest_stamp=stamp)
    cov = figures.grasp_coverage(built["root"], str(out_dir), manifest_stamp=stamp)
    paths += [p for p in (cov["csv"], cov["chart"]) if p]
    built["coverage"] = cov["table"]
    return paths


@flow(name="bigrasp-prepare")
def prepare_flow(cfg: dict, config_yaml: str = "") -> dict:
    run_id = open_run(cfg, config_yaml, cfg["tracking"]["pipeline_experiment"], "prepare",
                      tags={"flow": "prepare", "dataset": cfg["data"]["name"]})
    status = "FAILED"
    try:
        built = build_dataset(cfg)
        if built.get("manifest"):
            out_dir = resolve_under_home(cfg["out_dir"]) / "prepare" / cfg["data"]["name"]
            pictures = dataset_figures(cfg, built, out_dir)
            log_files(run_id, [built["manifest"]], "dataset")
            log_files(run_id, pictures, "pictures")
            log_metrics(run_id, {f"data/coverage/{k}": v for k, v in built["coverage"].items()})
            log_metrics(run_id, {f"data/rank_fit_spearman/{k}": v for k, v in built["spearman"].items()})
            built["pictures"] = pictures
        log_metrics(run_id, {"data/objects": len(built["specs"]), "data/errors": len(built["errors"])})
        status = "FINISHED"
        return {**built, "run_id": run_id}
    finally:
        close_run(run_id, status)
