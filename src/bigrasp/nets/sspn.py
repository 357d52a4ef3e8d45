"""SSPN: single-handed saliency from local patches (paper Sec. 3.2, after Zhang et al. 2020).

For each point x_i the patch is its k nearest neighbours (itself included) in the normalised frame;
each neighbour j contributes (x_j − x_i, n_j) and, when ``use_global_position`` is on, the centre's
position x_i is concatenated to the pooled patch feature (a patch alone cannot tell a mug's handle
from its rim, so global position is on by default; the paper is silent). A small channels-last
PointNet (shared per-neighbour MLP → max-pool over the patch → MLP head → sigmoid) gives s°_i ∈ [0,1].
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from scipy.spatial import cKDTree
from torch import nn

from bigrasp.errors import InputError


@dataclass
class SSPNArch:
    k: int = 32
    use_global_position: bool = True
    patch_widths: tuple[int, ...] = (64, 128)
    head_widths: tuple[int, ...] = (128, 64)


def _mlp(widths: Sequence[int], *, last_relu: bool) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(widths[:-1], widths[1:])):
        layers.append(nn.Linear(a, b))
        if i < len(widths) - 2 or last_relu:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class SSPN(nn.Module):
    """Patch PointNet: (B, k, 6) neighbour features [+ (B, 3) centres] -> (B,) saliency in [0, 1]."""

    def __init__(self, arch: SSPNArch | None = None) -> None:
        super().__init__()
        self.arch = arch or SSPNArch()
        a = self.arch
        self.patch_mlp = _mlp([6, *a.patch_widths], last_relu=True)
        head_in = a.patch_widths[-1] + (3 if a.use_global_position else 0)
        self.head = _mlp([head_in, *a.head_widths, 1], last_relu=False)

    def forward(self, patches: torch.Tensor, centers: torch.Tensor | None = None) -> torch.Tensor:
        feat = self.patch_mlp(patches).max(dim=1).values          # (B, C) pooled over the k points
        return self._head(feat, centers)

    def _head(self, feat: torch.Tensor, centers: torch.Tensor | None) -> torch.Tensor:
        if self.arch.use_global_position:
            feat = torch.cat([feat, centers], dim=-1)              # (B, C + 3)
        return torch.sigmoid(self.head(feat).squeeze(-1))          # (B,)

    def forward_cloud(self, points: torch.Tensor, normals: torch.Tensor, knn: torch.Tensor,
                      centers_idx: torch.Tensor) -> torch.Tensor:
        """Same result as ``forward(*gather_patches(...))``, faster: the first (linear) layer is
        applied once per point, W·[x_j − x_i, n_j] + c = (W_x x_j + W_n n_j + c) − W_x x_i, and only
        its output is gathered into patches."""
        first = self.patch_mlp[0]
        w_x, w_n = first.weight[:, :3], first.weight[:, 3:]         # (H, 3) each
        per_point = points @ w_x.T + normals @ w_n.T + first.bias   # (N, H)
        c = points[centers_idx]                                     # (B, 3)
        h = per_point[knn[centers_idx]] - (c @ w_x.T).unsqueeze(1)  # (B, k, H)
        feat = self.patch_mlp[1:](h).max(dim=1).values              # (B, C)
        return self._head(feat, c)


def check_cloud(points, normals) -> tuple[np.ndarray, np.ndarray]:
    p = np.asarray(points, dtype=np.float32)
    n = np.asarray(normals, dtype=np.float32)
    if p.ndim != 2 or p.shape[1] != 3 or n.shape != p.shape:
        raise InputError("points", f"expected matching (N, 3) points and normals, got {p.shape}, {n.shape}")
    if not (np.isfinite(p).all() and np.isfinite(n).all()):
        raise InputError("points", "points and normals must be finite")
    return p, n


def knn_indices(points: np.ndarray, k: int) -> np.ndarray:
    """(N, k) indices of each point's k nearest neighbours (itself first), via cKDTree."""
    k_eff = min(k, points.shape[0])
    _, idx = cKDTree(points).query(points, k=k_eff, workers=-1)
    idx = np.asarray(idx, dtype=np.int64).reshape(points.shape[0], k_eff)
    if k_eff < k:  # tiny clouds: repeat neighbours so every patch has k entries
        idx = idx[:, np.arange(k) % k_eff]
    return idx


def gather_patches(points: torch.Tensor, normals: torch.Tensor, knn: torch.Tensor,
                   centers_idx: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Patch features for the centres ``centers_idx`` (B,): ((B, k, 6), (B, 3))."""
    nb = knn[centers_idx]                                      # (B, k)
    c = points[centers_idx]                                    # (B, 3)
    rel = points[nb] - c.unsqueeze(1)                          # (B, k, 3) centred on x_i
    return torch.cat([rel, normals[nb]], dim=-1), c            # (B, k, 6), (B, 3)


def sspn_saliency_map(model: SSPN, points, normals, batch_size: int = 8192) -> np.ndarray:
    """Run SSPN over every point of one cloud (normalised frame) in batches: (N,) s° in [0, 1]."""
    p_np, n_np = check_cloud(points, normals)
    knn = torch.as_tensor(knn_indices(p_np, model.arch.k))
    p, n = torch.as_tensor(p_np), torch.as_tensor(n_np)
    out = torch.empty(p.shape[0])
    was_training = model.training
    model.eval()
    with torch.inference_mode():
        for start in range(0, p.shape[0], batch_size):
            idx = torch.arange(start, min(start + batch_size, p.shape[0]))
            out[idx] = model.forward_cloud(p, n, knn, idx)
    model.train(was_training)
    return out.numpy(force=True)
