"""Training SSPN on the single-hand saliency S of the training objects (paper Sec. 3.2 / 4.1).

One epoch draws ``points_per_object`` patch centres from every training object (seeded by
``seed + epoch``, so a resumed run draws the same samples as an uninterrupted one) and fits s° to S
with the mean squared error. With ``checkpoint_dir`` set, the state is saved after every epoch
through :class:`FileCheckpoint` and a killed run resumes after its last completed epoch.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch

from bigrasp.errors import InputError
from bigrasp.nets.sspn import SSPN, SSPNArch, check_cloud, gather_patches, knn_indices
from bigrasp.records import ObjectRecord
from bigrasp.training.checkpoint import FileCheckpoint, capture_rng_state, restore_rng_state
from bigrasp.configs import require_positive

EpochCallback = Callable[[int, dict[str, float]], None]


@dataclass
class SSPNConfig:
    k: int = 32
    use_global_position: bool = True
    patch_widths: tuple[int, ...] = (64, 128)
    head_widths: tuple[int, ...] = (128, 64)
    epochs: int = 30
    points_per_object: int = 1000
    batch_size: int = 256
    lr: float = 1e-3
    weight_decay: float = 0.0
    seed: int = 0
    checkpoint_dir: str | None = None
    checkpoint_name: str = "sspn"

    def arch(self) -> SSPNArch:
        return SSPNArch(k=self.k, use_global_position=self.use_global_position,
                        patch_widths=tuple(self.patch_widths), head_widths=tuple(self.head_widths))

    def validate(self) -> None:
        require_positive(self, "train.sspn", ('epochs', 'batch_size', 'lr', 'points_per_object', 'k'))
        require_positive(self, "train.sspn", ('seed',), allow_zero=True)


def sspn_to_state(model: SSPN) -> dict[str, Any]:
    """A weights_only-safe dict that rebuilds the model with :func:`sspn_from_state`."""
    return {"arch": asdict(model.arch), "model": model.state_dict()}


def _arch_from_dict(a: dict[str, Any]) -> SSPNArch:
    return SSPNArch(k=int(a["k"]), use_global_position=bool(a["use_global_position"]),
                    patch_widths=tuple(a["patch_widths"]), head_widths=tuple(a["head_widths"]))


def sspn_from_state(state: dict[str, Any]) -> SSPN:
    model = SSPN(_arch_from_dict(state["arch"]))
    model.load_state_dict(state["model"])
    return model.eval()


@dataclass
class _PatchData:
    points: torch.Tensor   # (M, 3) all training objects concatenated, normalised frames
    normals: torch.Tensor  # (M, 3)
    knn: torch.Tensor      # (M, k) global indices (per-object neighbours, offset)
    target: torch.Tensor   # (M,) S
    spans: list[tuple[int, int]]


def _patch_data(records: Sequence[ObjectRecord], k: int) -> _PatchData:
    if not records:
        raise InputError("records", "no training objects for SSPN")
    pts, nrm, knn, tgt, spans, off = [], [], [], [], [], 0
    for rec in records:
        p, n = check_cloud(rec.normalised_points, rec.normals)
        s = np.asarray(rec.saliency, dtype=np.float32).reshape(-1)
        if s.shape[0] != p.shape[0]:
            raise InputError(rec.id, "saliency and points differ in length")
        pts.append(p), nrm.append(n), tgt.append(s)
        knn.append(knn_indices(p, k) + off)
        spans.append((off, off + p.shape[0]))
        off += p.shape[0]
    cat = lambda xs: torch.as_tensor(np.concatenate(xs))  # noqa: E731
    return _PatchData(cat(pts), cat(nrm), cat(knn), cat(tgt), spans)


def _epoch_samples(data: _PatchData, per_object: int, seed: int) -> torch.Tensor:
    rng = np.random.default_rng(seed)
    picks = [rng.choice(np.arange(a, b), size=min(per_object, b - a), replace=False) for a, b in data.spans]
    return torch.as_tensor(rng.permutation(np.concatenate(picks)))


def _run_epoch(model: SSPN, opt: torch.optim.Optimizer, data: _PatchData, idx: torch.Tensor,
               batch_size: int) -> float:
    model.train()
    total = 0.0
    for start in range(0, idx.shape[0], batch_size):
        batch = idx[start:start + batch_size]
        patches, centers = gather_patches(data.points, data.normals, data.knn, batch)
        loss = torch.mean((model(patches, centers) - data.target[batch]) ** 2)
        opt.zero_grad()
        loss.backward()
        opt.step()
        total += loss.item() * batch.shape[0]
    return total / max(idx.shape[0], 1)


def train_sspn(records: Sequence[ObjectRecord], cfg: SSPNConfig | None = None, *,
               on_epoch: EpochCallback | None = None) -> SSPN:
    """Fit SSPN to the records' saliency S (MSE); resumes from ``cfg.checkpoint_dir`` if present."""
    cfg = cfg or SSPNConfig()
    torch.manual_seed(cfg.seed)
    model = SSPN(cfg.arch())
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    ckpt = FileCheckpoint(cfg.checkpoint_dir, cfg.checkpoint_name) if cfg.checkpoint_dir else None
    start = 0
    if ckpt is not None and (state := ckpt.load()) is not None:
        if _arch_from_dict(state["arch"]) != model.arch:
            raise InputError(ckpt.path, "checkpoint was written for a different SSPN architecture")
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        restore_rng_state(state["rng"])
        start = int(state["epoch"]) + 1
    data = _patch_data(records, cfg.k)
    for epoch in range(start, cfg.epochs):
        idx = _epoch_samples(data, cfg.points_per_object, cfg.seed + epoch)
        loss = _run_epoch(model, opt, data, idx, cfg.batch_size)
        if ckpt is not None:
            ckpt.save({**sspn_to_state(model), "optimizer": opt.state_dict(),
                       "rng": capture_rng_state(), "loss": loss}, epoch)
        if on_epoch is not None:
            on_epoch(epoch, {"loss": loss})
    return model.eval()
