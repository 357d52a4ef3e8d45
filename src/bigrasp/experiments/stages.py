"""The learning stages as plain functions over a work folder, the nodes of the stage graph
(``bigrasp.experiments.core``): each writes its model/maps into ``work`` and returns paths.

Every stage takes ``device=`` (the config's top-level ``device``: cpu, cuda, cuda:N, auto) and runs
on it (``bigrasp.compute_device.on_device``); what it saves is on the CPU."""
from __future__ import annotations

import functools
import json
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path

import torch

from bigrasp.compute_device import on_device
from bigrasp.configs import from_mapping
from bigrasp.model_set import InferenceConfig, ModelSet, cpu_state, load_weights
from bigrasp.nets.bcpn import BCPN
from bigrasp.records import ObjectRecord
from bigrasp.training import maps as M
from bigrasp.training.bcpn_trainer import BCPNTrainConfig, train_bcpn
from bigrasp.training.bspn_trainer import BSPNTrainConfig, build_bspn, chain_from_states, train_bspn
from bigrasp.training.checkpoint import FileCheckpoint
from bigrasp.training.correction_trainer import (CorrectionConfig, correction_from_state, correction_to_state,
                                                 train_correction)
from bigrasp.training.sspn_trainer import SSPNConfig, sspn_from_state, sspn_to_state, train_sspn


EpochLog = Callable[[int, dict], None]


def _save(obj, path: Path) -> str:
    torch.save(cpu_state(obj), path)
    return str(path)


def _device_stage(fn):
    """``fn`` with a ``device=`` keyword (default cpu): its body runs with that device as torch's default."""
    @functools.wraps(fn)
    def run(*args, device: str | None = "cpu", **kwargs):
        with on_device(device):
            return fn(*args, **kwargs)
    return run


def _history(work: Path, history) -> str:
    path = work / "history.json"
    path.write_text(json.dumps(history, default=lambda o: None))
    return str(path)


def _recorder(history: list, on_epoch: EpochLog | None):
    def record(epoch: int, metrics: dict) -> None:
        history.append(metrics)
        if on_epoch is not None:
            on_epoch(epoch, metrics)
    return record


@_device_stage
def sspn_stage(work: Path, recs: Sequence[ObjectRecord], cfg: dict, target: str = "saliency", *,
               on_epoch: EpochLog | None = None) -> dict:
    """Train SSPN on ``rec.<target>`` (the single-hand saliency S, or another per-point map)."""
    c = replace(from_mapping(SSPNConfig, cfg, "train.sspn"), checkpoint_dir=str(work / "checkpoints"))
    history: list = []
    model = train_sspn(recs, c, on_epoch=_recorder(history, on_epoch))
    return {"model": _save(sspn_to_state(model), work / "sspn.pt"), "history": _history(work, history)}


@_device_stage
def sspn_maps_stage(work: Path, recs: Sequence[ObjectRecord], model: str) -> dict:
    maps = M.sspn_maps(sspn_from_state(load_weights(model)), recs)
    return {"maps": str(M.save_maps(work / "s0.npz", maps))}


@_device_stage
def correction_stage(work: Path, recs: Sequence[ObjectRecord], cfg: dict, s0_maps: str, *,
                     on_epoch: EpochLog | None = None) -> dict:
    c = replace(from_mapping(CorrectionConfig, cfg, "train.correction"), checkpoint_dir=str(work / "checkpoints"))
    s0 = M.load_maps(s0_maps, [r.id for r in recs])
    history: list = []
    model = train_correction(recs, [s0[r.id] for r in recs], c, on_epoch=_recorder(history, on_epoch))
    return {"model": _save(correction_to_state(model), work / "correction.pt"), "history": _history(work, history)}


@_device_stage
def correction_maps_stage(work: Path, recs: Sequence[ObjectRecord], model: str, s0_maps: str) -> dict:
    ids = [r.id for r in recs]
    maps = M.correction_maps(correction_from_state(load_weights(model)), recs, M.load_maps(s0_maps, ids))
    return {"maps": str(M.save_maps(work / "s.npz", maps))}


@_device_stage
def bspn_stage(work: Path, recs: Sequence[ObjectRecord], cfg: dict, s_maps: str, *,
               on_epoch: EpochLog | None = None, on_update=None) -> dict:
    """Train BSPN; ``bspn.pt`` also keeps the model as it was at each S <- B update, which
    inference replays (``bigrasp.training.iterative.replay_chain``)."""
    c = from_mapping(BSPNTrainConfig, cfg, "train.bspn")
    s = M.load_maps(s_maps, [r.id for r in recs])
    model, history = train_bspn(recs, [s[r.id] for r in recs], c, on_epoch=on_epoch, on_update=on_update,
                                checkpoint=FileCheckpoint(work / "checkpoints", "bspn"))
    hist = {k: history.get(k) for k in ("epochs", "updates", "stopped", "stopped_at_epoch")}
    state = {"model": model.state_dict(), "snapshots": history["snapshots"]}
    return {"model": _save(state, work / "bspn.pt"), "history": _history(work, hist)}


def load_bspn(model: str, cfg: dict) -> tuple:
    """(network, its config, the update-time snapshots as networks) from a ``bspn.pt``."""
    state = load_weights(model)
    c = from_mapping(BSPNTrainConfig, cfg, "train.bspn")
    net = build_bspn(c)
    net.load_state_dict(state["model"])
    return net.eval(), c, chain_from_states(c, state.get("snapshots"))


@_device_stage
def bspn_maps_stage(work: Path, recs: Sequence[ObjectRecord], model: str, cfg: dict, s_maps: str) -> dict:
    net, c, chain = load_bspn(model, cfg)
    maps = M.bimanual_maps(net, recs, M.load_maps(s_maps, [r.id for r in recs]), c, chain)
    return {"maps": str(M.save_maps(work / "b.npz", maps))}


@_device_stage
def bcpn_stage(work: Path, recs: Sequence[ObjectRecord], cfg: dict, bspn_cfg: dict, b_maps: str,
               s_maps: str, *, on_epoch: EpochLog | None = None) -> dict:
    """Train BCPN on B; the corrected single-hand maps S set its yaw frame (see ``BCPN``)."""
    c = from_mapping(BCPNTrainConfig, {**cfg, "aux": bspn_cfg}, "train.bcpn")
    ids = [r.id for r in recs]
    b, s = M.load_maps(b_maps, ids), M.load_maps(s_maps, ids)
    model, history = train_bcpn(recs, [b[i] for i in ids], c, yaw_maps=[s[i] for i in ids], on_epoch=on_epoch,
                                checkpoint=FileCheckpoint(work / "checkpoints", "bcpn"))
    return {"model": _save({"model": model.state_dict()}, work / "bcpn.pt"), "history": _history(work, history)}


def build_model_set(sspn: str, correction: str, bspn: str, bcpn: str, train: dict, inference: dict) -> ModelSet:
    """The four trained networks and the inference config as a ModelSet (the graph's ``model-set`` stage)."""
    inference = {k: v for k, v in inference.items() if k != "tau_c"}  # an evaluation setting
    bcpn_cfg = from_mapping(BCPNTrainConfig, {**train["bcpn"], "aux": train["bspn"]}, "train.bcpn")
    arch = {"enc_widths": list(bcpn_cfg.enc_widths), "dec_widths": list(bcpn_cfg.dec_widths), "norm": bcpn_cfg.norm,
            "canonical_yaw": bcpn_cfg.canonical_yaw}
    cfg = from_mapping(InferenceConfig, {**inference, "bspn": train["bspn"], "bcpn_tau": bcpn_cfg.tau,
                                         "bcpn_arch": arch}, "inference")
    b_net, bspn_cfg, chain = load_bspn(bspn, train["bspn"])
    cfg.bspn = bspn_cfg
    c_net = BCPN(bcpn_cfg.enc_widths, bcpn_cfg.dec_widths, bcpn_cfg.norm, bcpn_cfg.canonical_yaw)
    c_net.load_state_dict(load_weights(bcpn)["model"])
    return ModelSet(sspn_from_state(load_weights(sspn)), correction_from_state(load_weights(correction)), b_net, c_net, cfg,
                    bspn_chain=chain)
