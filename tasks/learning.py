"""Prefect tasks of the learning stages. Each trains or applies one network and writes its files
into its own cached folder (see ``artifact_task``): changing a late stage's config never retrains
an early one, and a killed training resumes from its checkpoint."""
from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

from prefect import get_run_logger

from bigrasp.configs import from_mapping
from bigrasp.datasets import load_dataset
from bigrasp.training import maps as M
from bigrasp.training.bcpn_trainer import BCPNTrainConfig, train_bcpn
from bigrasp.training.bspn_trainer import BSPNTrainConfig, train_bspn
from bigrasp.training.checkpoint import FileCheckpoint
from bigrasp.training.correction_trainer import CorrectionConfig, correction_from_state, correction_to_state, train_correction
from bigrasp.training.sspn_trainer import SSPNConfig, sspn_from_state, sspn_to_state, train_sspn

from .caching import artifact_task

NETS = ("bigrasp.nets", "bigrasp.training", "bigrasp.losses", "bigrasp.physics")


def _epoch_logger(stage: str, total: int):
    logger = get_run_logger()

    def log(epoch: int, metrics: dict) -> None:
        if epoch == 0 or (epoch + 1) % max(1, total // 10) == 0 or epoch + 1 == total:
            shown = ", ".join(f"{k}={v:.4f}" for k, v in metrics.items() if isinstance(v, float))
            logger.info("%s epoch %d/%d: %s", stage, epoch + 1, total, shown)
    return log


def _write_history(work: Path, history) -> str:
    path = work / "history.json"
    path.write_text(json.dumps(history, default=lambda o: None))
    return str(path)


def _torch_save(obj, path: Path) -> str:
    import torch

    torch.save(obj, path)
    return str(path)


def _torch_load(path: str):
    import torch

    return torch.load(path, map_location="cpu", weights_only=True)


@artifact_task("train-sspn", *NETS)
def train_sspn_task(work: str, root: str, stamp: str, train_ids: list[str], cfg: dict) -> dict:
    c = from_mapping(SSPNConfig, cfg, "train.sspn")
    c = replace(c, checkpoint_dir=str(Path(work) / "checkpoints"))
    history: list = []
    log = _epoch_logger("sspn", c.epochs)
    model = train_sspn(load_dataset(root).records_by_id(train_ids), c,
                       on_epoch=lambda e, m: (history.append(m), log(e, m)))
    return {"model": _torch_save(sspn_to_state(model), Path(work) / "sspn.pt"),
            "history": _write_history(Path(work), history)}


@artifact_task("sspn-maps", *NETS)
def sspn_maps_task(work: str, root: str, stamp: str, ids: list[str], model: str) -> dict:
    net = sspn_from_state(_torch_load(model))
    maps = M.sspn_maps(net, load_dataset(root).records_by_id(ids))
    return {"maps": str(M.save_maps(Path(work) / "s0.npz", maps))}


@artifact_task("train-correction", *NETS)
def train_correction_task(work: str, root: str, stamp: str, train_ids: list[str], cfg: dict,
                          s0_maps: str) -> dict:
    c = from_mapping(CorrectionConfig, cfg, "train.correction")
    c = replace(c, checkpoint_dir=str(Path(work) / "checkpoints"))
    recs = load_dataset(root).records_by_id(train_ids)
    s0 = M.load_maps(s0_maps, train_ids)
    history: list = []
    log = _epoch_logger("correction", c.epochs)
    model = train_correction(recs, [s0[r.id] for r in recs], c,
                             on_epoch=lambda e, m: (history.append(m), log(e, m)))
    return {"model": _torch_save(correction_to_state(model), Path(work) / "correction.pt"),
            "history": _write_history(Path(work), history)}


@artifact_task("correction-maps", *NETS)
def correction_maps_task(work: str, root: str, stamp: str, ids: list[str], model: str, s0_maps: str) -> dict:
    net = correction_from_state(_torch_load(model))
    maps = M.correction_maps(net, load_dataset(root).records_by_id(ids), M.load_maps(s0_maps, ids))
    return {"maps": str(M.save_maps(Path(work) / "s.npz", maps))}


@artifact_task("train-bspn", *NETS)
def train_bspn_task(work: str, root: str, stamp: str, train_ids: list[str], cfg: dict, s_maps: str) -> dict:
    c = from_mapping(BSPNTrainConfig, cfg, "train.bspn")
    recs = load_dataset(root).records_by_id(train_ids)
    s = M.load_maps(s_maps, train_ids)
    log = _epoch_logger("bspn", c.epochs)
    logger = get_run_logger()
    model, history = train_bspn(
        recs, [s[r.id] for r in recs], c, on_epoch=log,
        on_update=lambda t, mb, bal: logger.info("bspn update S^%d = B^%d: mean labelled B %.3f, "
                                                 "balance %.3f", t, t - 1, mb, bal),
        checkpoint=FileCheckpoint(Path(work) / "checkpoints", "bspn"))
    hist = {k: history.get(k) for k in ("epochs", "updates", "stopped", "stopped_at_epoch")}
    return {"model": _torch_save({"model": model.state_dict()}, Path(work) / "bspn.pt"),
            "history": _write_history(Path(work), hist)}


@artifact_task("bspn-maps", *NETS)
def bspn_maps_task(work: str, root: str, stamp: str, ids: list[str], model: str, cfg: dict,
                   s_maps: str) -> dict:
    from bigrasp.training.bspn_trainer import build_bspn

    c = from_mapping(BSPNTrainConfig, cfg, "train.bspn")
    net = build_bspn(c)
    net.load_state_dict(_torch_load(model)["model"])
    maps = M.bimanual_maps(net, load_dataset(root).records_by_id(ids), M.load_maps(s_maps, ids), c)
    return {"maps": str(M.save_maps(Path(work) / "b.npz", maps))}


@artifact_task("train-bcpn", *NETS)
def train_bcpn_task(work: str, root: str, stamp: str, train_ids: list[str], cfg: dict, bspn_cfg: dict,
                    b_maps: str) -> dict:
    c = from_mapping(BCPNTrainConfig, {**cfg, "aux": bspn_cfg}, "train.bcpn")
    recs = load_dataset(root).records_by_id(train_ids)
    b = M.load_maps(b_maps, train_ids)
    model, history = train_bcpn(recs, [b[r.id] for r in recs], c, on_epoch=_epoch_logger("bcpn", c.epochs),
                                checkpoint=FileCheckpoint(Path(work) / "checkpoints", "bcpn"))
    return {"model": _torch_save({"model": model.state_dict()}, Path(work) / "bcpn.pt"),
            "history": _write_history(Path(work), history)}


@artifact_task("model-set", *NETS, "bigrasp.model_set", "bigrasp.experiments")
def model_set_task(work: str, sspn: str, correction: str, bspn: str, bcpn: str, train: dict,
                   inference: dict) -> dict:
    from bigrasp.experiments.stages import build_model_set

    ms = build_model_set(sspn, correction, bspn, bcpn, train, inference)
    return {"model_dir": str(ms.save(Path(work) / "model"))}
