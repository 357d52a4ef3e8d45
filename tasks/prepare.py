"""Prefect tasks of `bigrasp prepare`: one per stage of building a dataset."""
from __future__ import annotations

import hashlib
from pathlib import Path

from prefect import get_run_logger, task

from bigrasp.annotation.bimanual import BimanualConfig
from bigrasp.annotation.crowd import CrowdConfig
from bigrasp.configs import from_mapping
from bigrasp.datasets import DataConfig
from bigrasp.datasets import build, plan, stages
from bigrasp.paths import dataset_dir

from .caching import file_task


def _progress():
    logger = get_run_logger()

    def report(stage: str, k: int, total: int, oid: str) -> None:
        if k == total or k % max(1, total // 10) == 0:
            logger.info("%s: %d/%d objects (%s)", stage, k, total, oid)

    return report


@task(name="plan-dataset")
def plan_dataset(data: dict, seed: int) -> dict:
    cfg = from_mapping(DataConfig, data, "data")
    root = dataset_dir(cfg.root, cfg.name)
    if cfg.source == "generated":
        specs = plan.plan_generated(cfg, seed)
    else:
        specs = plan.plan_meshes(cfg.mesh_folder(), seed)
    root.mkdir(parents=True, exist_ok=True)
    return {"root": str(root), "specs": [s.as_dict() for s in specs]}


def _specs(specs: list[dict]) -> list[plan.ObjectSpec]:
    return [plan.ObjectSpec(**s) for s in specs]


@file_task("make-meshes", "meshes/{id}.obj", "bigrasp.objects", "bigrasp.datasets.stages")
def make_meshes(root: str, specs: list[dict], data: dict) -> dict:
    cfg = from_mapping(DataConfig, data, "data")
    res, errors = build.run_stage("mesh", stages.make_mesh, _specs(specs),
                                  (Path(root), cfg.units, cfg.up, cfg.max_faces), cfg.workers, _progress())
    return {"info": res, "errors": errors}


@file_task("sample-surface", "stages/sample/{id}.npz", "bigrasp.objects", "bigrasp.datasets.stages")
def sample_surfaces(root: str, specs: list[dict], n_points: int, workers: int) -> dict:
    _, errors = build.run_stage("sample", stages.sample, _specs(specs), (Path(root), n_points),
                                workers, _progress())
    return {"errors": errors}


@file_task("single-hand-saliency", "stages/saliency/{id}.npz", "bigrasp.annotation", "bigrasp.datasets.stages")
def single_hand_saliency(root: str, specs: list[dict], crowd: dict, workers: int) -> dict:
    cfg = from_mapping(CrowdConfig, crowd, "crowd")
    _, errors = build.run_stage("saliency", stages.single_hand, _specs(specs), (Path(root), cfg),
                                workers, _progress())
    return {"errors": errors, "spearman": build.rank_fit_summary(_specs(specs), Path(root))}


@file_task("bimanual-annotation", "stages/bimanual/{id}.npz", "bigrasp.annotation", "bigrasp.datasets.stages")
def bimanual_annotation(root: str, specs: list[dict], bimanual: dict, disturbed: bool, workers: int) -> dict:
    cfg = from_mapping(BimanualConfig, bimanual, "bimanual")
    _, errors = build.run_stage("bimanual", stages.bimanual, _specs(specs),
                                (Path(root), cfg, disturbed), workers, _progress())
    return {"errors": errors}


@file_task("write-dataset", "{id}.npz", "bigrasp.datasets", "bigrasp.records", extra=("manifest.parquet",))
def write_dataset(root: str, specs: list[dict], mesh_info: dict) -> dict:
    manifest, rows = build.assemble(_specs(specs), Path(root), mesh_info)
    by_cat: dict[str, dict[str, int]] = {}
    for r in rows:
        c = by_cat.setdefault(r["category"], {"train": 0, "test": 0, "val": 0})
        c[r["split"]] = c.get(r["split"], 0) + 1
    return {"manifest": str(manifest), "counts": by_cat, "stamp": dataset_stamp(Path(root), manifest, specs)}


def dataset_stamp(root: Path, manifest: Path, specs: list[dict]) -> str:
    """What the learning stages' caches key on: a hash of the manifest and of every record file's
    bytes (points, saliency, labels), so new annotations or a resampled object retrain, while a
    re-run that writes the same records does not."""
    digest = hashlib.sha256(Path(manifest).read_bytes())
    for spec in sorted(specs, key=lambda s: s["id"]):
        digest.update(spec["id"].encode())
        digest.update((root / f"{spec['id']}.npz").read_bytes())
    return digest.hexdigest()[:16]
