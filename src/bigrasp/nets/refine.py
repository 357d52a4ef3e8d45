"""The physics-aware refinement MLP (paper Sec. 3.4): per-point (P, B, one-hot L̂) -> R.

Channels-last per-point MLP (``nn.Linear`` acts on the last axis), so it runs on ``(N, 7)`` or
``(B, N, 7)``. The last layer starts at zero, so R = 0 and B_r = B before the first step: the
refinement starts exactly from the human-preference map.
"""
from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

N_LABELS = 3  # 0 none, 1 right, 2 left


def refine_features(points: torch.Tensor, b: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """concat(P, B, one_hot(L̂)): (N, 3), (N,), (N,) -> (N, 7)."""
    onehot = nn.functional.one_hot(labels.long(), N_LABELS).to(points.dtype)  # (N, 3)
    return torch.cat([points, b.unsqueeze(-1), onehot], dim=-1)


class RefineMLP(nn.Module):
    """Per-point MLP producing the refined adjustment R (..., N) from (..., N, 7) features."""

    def __init__(self, hidden: Sequence[int] = (64, 64), in_channels: int = 3 + 1 + N_LABELS) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        width = in_channels
        for h in hidden:
            layers += [nn.Linear(width, h), nn.ReLU()]
            width = h
        last = nn.Linear(width, 1)
        nn.init.zeros_(last.weight)
        nn.init.zeros_(last.bias)
        self.mlp = nn.Sequential(*layers, last)

    def forward(self, feats: torch.Tensor) -> torch.Tensor:
        return self.mlp(feats).squeeze(-1)  # (..., N)
