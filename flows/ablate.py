"""`bigrasp ablate`: the paper's seven baselines and the full model (Sec. 4.2, conf/experiment/)
over several seeds — one parent MLflow run in ``tracking.ablation_experiment``, one child run per
variant × seed, a mean ± std table, a bar chart, a gallery and an HTML report."""
from __future__ import annotations

from pathlib import Path

from prefect import flow, get_run_logger

from bigrasp.experiments import diff_flat, set_flat, with_seed
from bigrasp.experiments.gallery import gallery_ids
from bigrasp.experiments.report import write_study_outputs
from bigrasp.paths import resolve_under_home
from bigrasp.tasks.ablate import variant_task
from bigrasp.tasks.learning import stage_cache_dir
from bigrasp.reporting.tables import ABLATION_VARIANTS
from bigrasp.tasks.tracking import close_run, log_files, log_metrics, open_run

from .config import compose
from .prepare import build_dataset
from .runners import task_runner, torch_threads, worker_api

# the variant list lives once, in the library (``ABLATION_VARIANTS``, the ablation table's row
# order); conf/ablate/default.yaml repeats it for overrides, and a test fails when the two drift
ABLATE_DEFAULTS = {"variants": list(ABLATION_VARIANTS), "seeds": [0, 1, 2], "gallery_objects": 4}


def ablate_settings(cfg: dict) -> dict:
    return {**ABLATE_DEFAULTS, **(cfg.get("ablate") or {})}


def variant_overlay(name: str) -> dict:
    """``{dotted key: value}`` that conf/experiment/<name>.yaml changes relative to the plain config."""
    return {k: a for k, (a, _) in diff_flat(compose([f"+experiment={name}"])[0], compose([])[0]).items()}


def seed_keys() -> list[str]:
    """Every key derived from the top-level ``seed`` (those that change when it changes), but not
    ``seed`` itself: the parent builds the dataset once from its own seed, so a child run's seed
    goes to training and inference only, and its logged config (``seed`` = the parent's) rebuilds
    the same data."""
    return sorted(k for k in diff_flat(compose(["seed=1"])[0], compose(["seed=2"])[0]) if k != "seed")


def variant_config(cfg: dict, overlay: dict, seed: int, keys: list[str]) -> dict:
    return with_seed(set_flat(cfg, overlay), seed, keys)


def split_ids(built: dict) -> tuple[list[str], list[str], list[tuple[str, str]]]:
    specs = built["specs"]
    test = [(s["id"], s["category"]) for s in specs if s["split"] == "test"]
    return [s["id"] for s in specs if s["split"] == "train"], [i for i, _ in test], test


@flow(name="bigrasp-ablate")
def ablate_flow(cfg: dict, config_yaml: str = "") -> dict:
    settings, exp = ablate_settings(cfg), cfg["tracking"]["ablation_experiment"]
    parent = open_run(cfg, config_yaml, exp, "ablate", tags={"flow": "ablate", "dataset": cfg["data"]["name"],
                                                               "runner": cfg["runner"]["kind"]})
    status = "FAILED"
    try:
        built = build_dataset(cfg)
        train_ids, test_ids, test = split_ids(built)
        cache = stage_cache_dir(resolve_under_home(cfg["out_dir"]) / "cache")
        keys, threads = seed_keys(), torch_threads(cfg["runner"])
        futures = [variant_task.submit(variant_config(cfg, variant_overlay(v), s, keys), v, s, built["root"],
                                       train_ids, test_ids, cache, parent, exp, tags={"variant": v}, threads=threads)
                   for v in settings["variants"] for s in settings["seeds"]]
        results = [f.result() for f in futures]
        out = resolve_under_home(cfg["out_dir"]) / "ablate" / f"{cfg['data']['name']}-{parent[:8]}"
        report = publish(parent, results, out, "bigrasp ablation (paper Sec. 4.2)",
                         gallery_ids(test, int(settings["gallery_objects"])))
        status = "FINISHED"
        return {"run_id": parent, "results": results, "report": report, "errors": built["errors"],
                "summary": summary_lines(report)}
    finally:
        close_run(parent, status)


def publish(parent: str, results: list[dict], out: Path, title: str, ids: list[str], name_key: str = "variant",
            notes: str = "") -> dict:
    """Write the outputs, log them to the parent run, and add the table as a Prefect artifact."""
    from prefect.artifacts import create_table_artifact

    report = write_study_outputs(results, out, title=title, gallery_ids=ids, name_key=name_key, notes=notes)
    log_files(parent, [report[k] for k in ("csv", "markdown", "chart", "gallery", "html", "rows_csv")], "report")
    table = report["table"]
    log_metrics(parent, {f"{v}/{c}": float(table.loc[v, c]) for v in table.index for c in table.columns
                         if c.endswith("_mean") and table.loc[v, c] == table.loc[v, c]})
    shown = report["display"].reset_index()
    create_table_artifact(key="ablation-table" if name_key == "variant" else "study-table",
                          table=[{k: str(v) for k, v in row.items()} for row in shown.to_dict("records")],
                          description=title)
    get_run_logger().info("report: %s", report["html"])
    return {k: v for k, v in report.items() if isinstance(v, str)} | {"markdown_table": _md(report)}


def _md(report: dict) -> str:
    return Path(report["markdown"]).read_text()


def summary_lines(report: dict) -> list[str]:
    return [report["markdown_table"], f"table: {report['csv']}", f"report: {report['html']}"]


def run_ablation(cfg: dict, config_yaml: str = "") -> dict:
    """``ablate_flow`` with the task runner the ``runner`` group asks for (chosen at call time)."""
    with worker_api(cfg["runner"]):
        return ablate_flow.with_options(task_runner=task_runner(cfg["runner"]))(cfg, config_yaml)
