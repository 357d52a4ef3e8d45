"""Training the correction module CM with L_correct (paper Eq. 2) on the bimanual labels.

Each step takes ``batch_size`` objects; each contributes ``n_points`` points drawn without
replacement (``None``: as many as the smallest object in the batch), so a batch stacks to
(B, n, ·). Object order and point draws are seeded by ``seed + epoch``, so a run resumed from its
checkpoint (saved after every epoch when ``checkpoint_dir`` is set) reproduces an uninterrupted one.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from bigrasp.errors import InputError
from bigrasp.losses import correction_loss
from bigrasp.nets.correction import CorrectionModule
from bigrasp.nets.pointnet import DECODER_WIDTHS, ENCODER_WIDTHS
from bigrasp.records import ObjectRecord
from bigrasp.training.checkpoint import FileCheckpoint, capture_rng_state, restore_rng_state
from bigrasp.configs import require_positive

EpochCallback = Callable[[int, dict[str, float]], None]


@dataclass
class CorrectionConfig:
    encoder_widths: tuple[int, ...] = ENCODER_WIDTHS
    decoder_widths: tuple[int, ...] = DECODER_WIDTHS
    epochs: int = 100
    batch_size: int = 4
    n_points: int | None = 2048
    lr: float = 1e-3
    canonical_yaw: bool = True   # see bigrasp.nets.yaw
    seed: int = 0
    checkpoint_dir: str | None = None
    checkpoint_name: str = "correction"

    def validate(self) -> None:
        require_positive(self, "train.correction", ('epochs', 'batch_size', 'lr'), optional=('n_points',))
        require_positive(self, "train.correction", ('seed',), allow_zero=True)


def correction_to_state(model: CorrectionModule) -> dict[str, Any]:
    return {"encoder_widths": list(model.encoder_widths), "decoder_widths": list(model.decoder_widths),
            "canonical_yaw": model.canonical_yaw, "model": model.state_dict()}


def correction_from_state(state: dict[str, Any]) -> CorrectionModule:
    model = CorrectionModule(tuple(state["encoder_widths"]), tuple(state["decoder_widths"]),
                             bool(state.get("canonical_yaw", False)))  # older sets: no yaw frame
    model.load_state_dict(state["model"])
    return model.eval()


def _object_tensors(records: Sequence[ObjectRecord], s0_maps: Sequence[np.ndarray]) -> list[tuple]:
    if not records or len(records) != len(s0_maps):
        raise InputError("records", "need one S° map per training object (and at least one object)")
    out = []
    for rec, s0 in zip(records, s0_maps):
        s0 = np.asarray(s0, dtype=np.float32).reshape(-1)
        if s0.shape[0] != rec.n_points or rec.labels.shape[0] != rec.n_points:
            raise InputError(rec.id, "S° map / labels do not match the object's points")
        out.append((torch.as_tensor(rec.normalised_points), torch.as_tensor(s0),
                    torch.as_tensor(np.asarray(rec.labels, dtype=np.int64))))
    return out


def _batches(objs: list[tuple], cfg: CorrectionConfig, seed: int):
    """Yield stacked (points (B, n, 3), s0 (B, n), labels (B, n)) batches for one epoch."""
    rng = np.random.default_rng(seed)
    order = rng.permutation(len(objs))
    for start in range(0, len(order), cfg.batch_size):
        chosen = [objs[i] for i in order[start:start + cfg.batch_size]]
        n = min(o[0].shape[0] for o in chosen)
        n = n if cfg.n_points is None else min(n, cfg.n_points)
        picks = [torch.as_tensor(rng.choice(o[0].shape[0], n, replace=False)) for o in chosen]
        yield tuple(torch.stack([o[j][p] for o, p in zip(chosen, picks)]) for j in range(3))


@torch.no_grad()
def recalibrate_batchnorm(model: torch.nn.Module, batches) -> None:
    """Re-estimate every BatchNorm's running statistics as the plain average over ``batches``
    (model inputs) with the final weights. The momentum-averaged statistics lag behind weights that
    moved during a short training, and eval-mode outputs then differ from training-mode ones."""
    bns = [m for m in model.modules() if isinstance(m, torch.nn.modules.batchnorm._BatchNorm)]
    saved = [bn.momentum for bn in bns]
    for bn in bns:
        bn.reset_running_stats()
        bn.momentum = None  # cumulative moving average = exact mean over the passes
    model.train()
    for inputs in batches:
        model(*inputs)
    for bn, mom in zip(bns, saved):
        bn.momentum = mom
    model.eval()


def train_correction(records: Sequence[ObjectRecord], s0_maps: Sequence[np.ndarray],
                     cfg: CorrectionConfig | None = None, *,
                     on_epoch: EpochCallback | None = None) -> CorrectionModule:
    """Fit CM so that S = S° + S^c → 1 on right-labelled points and → 0 elsewhere (Eq. 2)."""
    cfg = cfg or CorrectionConfig()
    torch.manual_seed(cfg.seed)
    model = CorrectionModule(cfg.encoder_widths, cfg.decoder_widths, cfg.canonical_yaw)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    ckpt = FileCheckpoint(cfg.checkpoint_dir, cfg.checkpoint_name) if cfg.checkpoint_dir else None
    start = 0
    if ckpt is not None and (state := ckpt.load()) is not None:
        if [list(state["encoder_widths"]), list(state["decoder_widths"])] != [
                list(model.encoder_widths), list(model.decoder_widths)]:
            raise InputError(ckpt.path, "checkpoint was written for different CM widths")
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        restore_rng_state(state["rng"])
        start = int(state["epoch"]) + 1
    objs = _object_tensors(records, s0_maps)
    model.train()
    for epoch in range(start, cfg.epochs):
        losses = []
        for points, s0, labels in _batches(objs, cfg, cfg.seed + epoch):
            loss = correction_loss(model(points, s0), labels)
            opt.zero_grad()
            loss.backward()
            opt.step()
            losses.append(loss.item())
        metrics = {"loss": float(np.mean(losses))}
        if ckpt is not None:
            ckpt.save({**correction_to_state(model), "optimizer": opt.state_dict(),
                       "rng": capture_rng_state(), **metrics}, epoch)
        if on_epoch is not None:
            on_epoch(epoch, metrics)
    recalibrate_batchnorm(model, ((p, s) for p, s, _ in _batches(objs, cfg, cfg.seed + cfg.epochs)))
    return model
