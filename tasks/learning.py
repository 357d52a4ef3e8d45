"""Prefect tasks of the learning stages. Each loads its records, calls one stage function of
``bigrasp.experiments.stages`` (the same calls the ablation runs use) and writes its files into its
own cached folder (see ``artifact_task``): changing a late stage's config never retrains an early
one, and a killed training resumes from its checkpoint."""
from __future__ import annotations

from pathlib import Path

from prefect import get_run_logger

from bigrasp.datasets import load_dataset
from bigrasp.experiments import stages as S

from .caching import artifact_task

NETS = ("bigrasp.nets", "bigrasp.training", "bigrasp.losses", "bigrasp.physics", "bigrasp.compute_device",
        "bigrasp.experiments.stages")


def _epoch_logger(stage: str, total: int):
    logger = get_run_logger()

    def log(epoch: int, metrics: dict) -> None:
        if epoch == 0 or (epoch + 1) % max(1, total // 10) == 0 or epoch + 1 == total:
            shown = ", ".join(f"{k}={v:.4f}" for k, v in metrics.items() if isinstance(v, float))
            logger.info("%s epoch %d/%d: %s", stage, epoch + 1, total, shown)
    return log


def _update_logger():
    logger = get_run_logger()
    return lambda t, mb, bal: logger.info("bspn update S^%d = B^%d: mean labelled B %.3f, balance %.3f",
                                          t, t - 1, mb, bal)


def _records(root: str, ids: list[str]):
    return load_dataset(root).records_by_id(ids)


@artifact_task("train-sspn", *NETS)
def train_sspn_task(work: str, root: str, stamp: str, train_ids: list[str], cfg: dict, device: str = "cpu") -> dict:
    return S.sspn_stage(Path(work), _records(root, train_ids), cfg,
                        on_epoch=_epoch_logger("sspn", int(cfg["epochs"])), device=device)


@artifact_task("sspn-maps", *NETS)
def sspn_maps_task(work: str, root: str, stamp: str, ids: list[str], model: str, device: str = "cpu") -> dict:
    return S.sspn_maps_stage(Path(work), _records(root, ids), model, device=device)


@artifact_task("train-correction", *NETS)
def train_correction_task(work: str, root: str, stamp: str, train_ids: list[str], cfg: dict,
                          s0_maps: str, device: str = "cpu") -> dict:
    return S.correction_stage(Path(work), _records(root, train_ids), cfg, s0_maps,
                              on_epoch=_epoch_logger("correction", int(cfg["epochs"])), device=device)


@artifact_task("correction-maps", *NETS)
def correction_maps_task(work: str, root: str, stamp: str, ids: list[str], model: str, s0_maps: str,
                         device: str = "cpu") -> dict:
    return S.correction_maps_stage(Path(work), _records(root, ids), model, s0_maps, device=device)


@artifact_task("train-bspn", *NETS)
def train_bspn_task(work: str, root: str, stamp: str, train_ids: list[str], cfg: dict, s_maps: str,
                    device: str = "cpu") -> dict:
    return S.bspn_stage(Path(work), _records(root, train_ids), cfg, s_maps,
                        on_epoch=_epoch_logger("bspn", int(cfg["epochs"])), on_update=_update_logger(), device=device)


@artifact_task("bspn-maps", *NETS)
def bspn_maps_task(work: str, root: str, stamp: str, ids: list[str], model: str, cfg: dict,
                   s_maps: str, device: str = "cpu") -> dict:
    return S.bspn_maps_stage(Path(work), _records(root, ids), model, cfg, s_maps, device=device)


@artifact_task("train-bcpn", *NETS)
def train_bcpn_task(work: str, root: str, stamp: str, train_ids: list[str], cfg: dict, bspn_cfg: dict,
                    b_maps: str, s_maps: str, device: str = "cpu") -> dict:
    return S.bcpn_stage(Path(work), _records(root, train_ids), cfg, bspn_cfg, b_maps, s_maps,
                        on_epoch=_epoch_logger("bcpn", int(cfg["epochs"])), device=device)


@artifact_task("model-set", *NETS, "bigrasp.model_set", "bigrasp.experiments")
def model_set_task(work: str, sspn: str, correction: str, bspn: str, bcpn: str, train: dict,
                   inference: dict) -> dict:
    ms = S.build_model_set(sspn, correction, bspn, bcpn, train, inference)
    return {"model_dir": str(ms.save(Path(work) / "model"))}
