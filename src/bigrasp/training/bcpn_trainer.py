"""Joint training of BCPN with its auxiliary BSPN branch (paper Sec. 3.3, Eq. 9)."""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import torch

from bigrasp import losses as L
from bigrasp.nets.bcpn import BCPN, DEFAULT_TAU, N_CLASSES
from bigrasp.nets.pointnet import (DECODER_WIDTHS, DEFAULT_NORM, ENCODER_WIDTHS,
                                  recalibrate_batchnorm)
from bigrasp.training.bspn_trainer import (BSPNTrainConfig, bspn_loss_terms,
                                          prepare_training_set)
from bigrasp.training.correspondence import pack_correspondences
from bigrasp.configs import require_positive, require_unit


@dataclass
class BCPNTrainConfig:
    """``aux`` holds the auxiliary branch's L_total weights and switches (Eq. 8); its
    epochs/n_points/seed are ignored in favour of the fields here. ``class_weighting``:
    "balanced" weights the CE by N / (3 * count_c) over the training labels, because labelled
    points are a small minority (an unweighted CE learns "all other"); "none" is the paper's
    plain mean."""

    epochs: int = 300
    lr: float = 1e-3
    batch_size: int = 8
    n_points: int = 5000
    w4: float = 1.5
    tau: float = DEFAULT_TAU
    class_weighting: str = "balanced"
    enc_widths: tuple[int, ...] = ENCODER_WIDTHS
    dec_widths: tuple[int, ...] = DECODER_WIDTHS
    norm: str = DEFAULT_NORM
    canonical_yaw: bool = True   # see bigrasp.nets.yaw
    seed: int = 0
    checkpoint_every: int = 10
    aux: BSPNTrainConfig = field(default_factory=BSPNTrainConfig)

    def validate(self) -> None:
        require_positive(self, "train.bcpn", ('epochs', 'batch_size', 'lr', 'n_points'))
        require_positive(self, "train.bcpn", ('w4', 'seed'), allow_zero=True)
        require_unit(self, "train.bcpn", ('tau',))


def class_weights(labels: torch.Tensor, mode: str) -> torch.Tensor | None:
    """CE class weights (3,) from all training labels (see :class:`BCPNTrainConfig`)."""
    if mode == "none":
        return None
    if mode != "balanced":
        raise ValueError(f"class_weighting must be 'balanced' or 'none', got {mode!r}")
    counts = torch.bincount(labels.reshape(-1), minlength=N_CLASSES).clamp(min=1).float()
    return counts.sum() / (N_CLASSES * counts)


@torch.no_grad()
def labelled_accuracy(model: BCPN, points: torch.Tensor, b: torch.Tensor,
                      labels: torch.Tensor, yaw: torch.Tensor | None = None) -> tuple[float, float]:
    """(accuracy on labelled points, accuracy on all points) of the argmax class, unmasked."""
    model.eval()
    pred = model.predict_logits(points, b, yaw).argmax(-1)
    lab = labels > 0
    acc_lab = (pred[lab] == labels[lab]).float().mean().item() if lab.any() else float("nan")
    return acc_lab, (pred == labels).float().mean().item()


def train_bcpn(records: Sequence, bimanual_maps: Sequence, cfg: BCPNTrainConfig, *,
               yaw_maps: Sequence | None = None,
               on_epoch: Callable[[int, dict], None] | None = None,
               checkpoint=None) -> tuple[BCPN, dict]:
    """Train BCPN on ``records`` with their bimanual maps B (each (N,), from BSPN) by
    L_classify = w4 CE + L_total (Eq. 9). ``yaw_maps``: the corrected single-hand maps S that set
    the yaw frame (see ``BCPN``; default B). ``checkpoint``: ``save(state, epoch)`` / ``load()``.
    Returns (model, history) with per-epoch metrics under "epochs"."""
    aux = replace(cfg.aux, n_points=cfg.n_points, seed=cfg.seed, variant_vectors_only=False)
    data = prepare_training_set(records, bimanual_maps, aux)
    yaw = data.s0 if yaw_maps is None else torch.as_tensor(np.stack(
        [np.asarray(m, np.float32)[i] for m, i in zip(yaw_maps, data.point_idx)]))   # (O, n)
    weights = class_weights(data.labels, cfg.class_weighting)
    torch.manual_seed(cfg.seed)
    model = BCPN(cfg.enc_widths, cfg.dec_widths, cfg.norm, cfg.canonical_yaw)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    history: dict = {"epochs": []}
    start = 0
    saved = checkpoint.load() if checkpoint is not None else None
    if saved is not None:
        model.load_state_dict(saved["model"])
        opt.load_state_dict(saved["optimizer"])
        start, history = int(saved["epoch"]), saved["history"]
    for epoch in range(start, cfg.epochs):
        metrics = _train_epoch(model, opt, data, yaw, weights, cfg, aux, epoch)
        bs = cfg.batch_size
        recalibrate_batchnorm(model, [(data.points[i:i + bs], data.s0[i:i + bs], yaw[i:i + bs])
                                      for i in range(0, yaw.shape[0], bs)])
        metrics["acc_labelled"], metrics["acc_all"] = labelled_accuracy(
            model, data.points, data.s0, data.labels, yaw)
        history["epochs"].append(metrics)
        if on_epoch is not None:
            on_epoch(epoch, metrics)
        if checkpoint is not None and ((epoch + 1) % cfg.checkpoint_every == 0
                                       or epoch + 1 == cfg.epochs):
            checkpoint.save({"model": model.state_dict(), "optimizer": opt.state_dict(),
                             "epoch": epoch + 1, "history": history}, epoch)
    return model, history


def _train_epoch(model, opt, data, yaw, weights, cfg: BCPNTrainConfig, aux: BSPNTrainConfig,
                 epoch: int) -> dict[str, float]:
    model.train()
    order = np.random.default_rng([cfg.seed, epoch, 11]).permutation(data.points.shape[0])
    batches = [order[i:i + cfg.batch_size] for i in range(0, order.size, cfg.batch_size)]
    sums: dict[str, float] = {}
    for idx in batches:
        p, lab, b = data.points[idx], data.labels[idx], data.s0[idx]
        logits, out = model(p, b, yaw[idx])
        packed = pack_correspondences([data.corr[i] for i in idx])
        terms = bspn_loss_terms(out, p, lab, b, packed, aux, psi="base")
        loss = L.classify_loss(logits, lab, terms["total"], w4=cfg.w4, class_weights=weights)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        for k, v in {"loss": loss, "l_total": terms["total"]}.items():
            sums[k] = sums.get(k, 0.0) + float(v.detach()) / len(batches)
    return sums
