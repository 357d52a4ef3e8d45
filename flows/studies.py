"""`bigrasp study robustness|generalisation|single_hand`: the studies of the paper's Sec. 4.3 as
one flow — one parent MLflow run in ``tracking.study_experiment`` (default ``bigrasp-studies``),
one child per arm × seed, a markdown/CSV table, a chart, a gallery and an HTML report.

A study (``conf/study/<name>.yaml``, selected with ``+study=<name>``) lists arms; each arm is a
config overlay (``config``) and optionally a ``method`` (``stacked_single_hand``). An arm whose
overlay changes ``data`` trains on its own dataset (e.g. the disturbed annotations) and is still
tested on the base dataset's test objects (the clean annotations)."""
from __future__ import annotations

import hashlib
import json

from prefect import flow

from bigrasp.errors import InputError
from bigrasp.experiments import deep_merge, with_seed
from bigrasp.experiments.gallery import gallery_ids
from bigrasp.paths import resolve_under_home
from bigrasp.tasks.ablate import variant_task
from bigrasp.tasks.learning import stage_cache_dir
from bigrasp.tasks.tracking import close_run, open_run

from .ablate import publish, seed_keys, summary_lines
from .prepare import build_dataset
from .runners import task_runner, torch_threads, worker_api


def arm_datasets(cfg: dict, arms: dict, base: dict) -> dict[str, dict]:
    """The dataset each arm trains on: the base one, or one built for the arm's own ``data``."""
    built: dict[str, dict] = {}
    out = {}
    for name, arm in arms.items():
        data = deep_merge(cfg, arm.get("config") or {})["data"]
        if data == cfg["data"]:
            out[name] = base
            continue
        tag = hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode()).hexdigest()[:8]
        if tag not in built:
            built[tag] = build_dataset({**cfg, "data": {**data, "name": f"{cfg['data']['name']}-{tag}"}})
        out[name] = built[tag]
    return out


def _ids(built: dict, split: str, categories) -> list[str]:
    return [s["id"] for s in built["specs"] if s["split"] == split and (not categories or s["category"] in categories)]


@flow(name="bigrasp-study")
def study_flow(cfg: dict, config_yaml: str = "") -> dict:
    study = cfg.get("study")
    if not study or not study.get("arms"):
        raise InputError("study", "no study selected: use `bigrasp study robustness|generalisation|single_hand`")
    exp = cfg["tracking"].get("study_experiment", "bigrasp-studies")
    parent = open_run(cfg, config_yaml, exp, f"study-{study['name']}",
                      tags={"flow": "study", "study": study["name"], "runner": cfg["runner"]["kind"]})
    status = "FAILED"
    try:
        base = build_dataset(cfg)
        test_ids = _ids(base, "test", study.get("test_categories"))
        if not test_ids:
            raise InputError(f"study {study['name']}", "no test objects in the requested categories")
        datasets = arm_datasets(cfg, study["arms"], base)
        cache, keys = stage_cache_dir(resolve_under_home(cfg["out_dir"]) / "cache"), seed_keys()
        futures = [variant_task.submit(with_seed(deep_merge(cfg, arm.get("config") or {}), s, keys), name, s,
                                       datasets[name]["root"], _ids(datasets[name], "train", None), test_ids, cache,
                                       parent, exp, tags={"study": study["name"], "arm": name},
                                       eval_root=base["root"], method=arm.get("method") or "joint",
                                       threads=torch_threads(cfg["runner"]))
                   for name, arm in study["arms"].items() for s in study.get("seeds") or [cfg["seed"]]]
        results = [f.result() for f in futures]
        cats = {s["id"]: s["category"] for s in base["specs"]}
        out = resolve_under_home(cfg["out_dir"]) / "studies" / f"{study['name']}-{parent[:8]}"
        report = publish(parent, results, out, f"bigrasp study: {study['name']} (paper Sec. 4.3)",
                         gallery_ids([(i, cats[i]) for i in test_ids], 4), name_key="variant",
                         notes=f"arms: {', '.join(study['arms'])}; tested on {len(test_ids)} objects")
        status = "FINISHED"
        return {"run_id": parent, "results": results, "report": report, "summary": summary_lines(report),
                "errors": base["errors"]}
    finally:
        close_run(parent, status)


def run_study(cfg: dict, config_yaml: str = "") -> dict:
    with worker_api(cfg["runner"]):
        return study_flow.with_options(task_runner=task_runner(cfg["runner"]))(cfg, config_yaml)
