"""BSPN, the bimanual saliency map prediction network (paper Sec. 3.2, Fig. 3).

Two PointNet encoder-decoders, both fed concat(P, S) per point (the paper's F_theta:(S|P); its
encoders are written E:(P) but the adjusted score cannot depend on S otherwise):

* E1 -> D3: the saliency correspondence vectors V (m = 3), trained by L_c (Eq. 3);
* E2 -> D4: the saliency adjusted score ΔS (m = 1); B = S + ΔS.

The paper swaps the f_s / f_t names between text and figure; we follow the reading in which the
inference path is E2 -> D4 (Sec. 3.2, "only E2 and D4 are used"), so E1's features serve V only.

Bounding B: the head is linear and the training losses see the raw B = S + ΔS (a clamp would kill
the gradient of every point that overshoots). Wherever B becomes a *map* -- inference output,
the iteration update S^t = B^(t-1), the stop metrics -- it is clamped to [0, 1]
(:func:`bimanual_map`), matching b_i in [0, 1] of Sec. 3.1.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch
from torch import nn

from bigrasp.nets.pointnet import (DECODER_WIDTHS, DEFAULT_NORM, ENCODER_WIDTHS, PointNetDecoder,
                                  PointNetEncoder)
from bigrasp.nets.yaw import canonical_points, from_canonical


@dataclass
class BSPNOutput:
    v: torch.Tensor       # (B, N, 3) correspondence vectors
    delta: torch.Tensor   # (B, N) adjusted score ΔS
    b: torch.Tensor       # (B, N) raw B = S + ΔS (unclamped, for the losses)


def bimanual_map(s: torch.Tensor, delta: torch.Tensor) -> torch.Tensor:
    """B = S + ΔS clamped to [0, 1] (see module docstring)."""
    return (s + delta).clamp(0.0, 1.0)


def point_features(points: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
    """concat(P, S): ``points`` (B, N, 3), ``s`` (B, N) -> (B, N, 4)."""
    return torch.cat([points, s[..., None].to(points.dtype)], dim=-1)


class BSPN(nn.Module):
    """The two encoder-decoders of BSPN. ``forward`` runs both (training); ``predict_delta`` only
    E2 -> D4 (inference)."""

    def __init__(self, in_channels: int = 4, enc_widths: Sequence[int] = ENCODER_WIDTHS,
                 dec_widths: Sequence[int] = DECODER_WIDTHS, norm: str = DEFAULT_NORM,
                 canonical_yaw: bool = False) -> None:
        super().__init__()
        self.canonical_yaw = bool(canonical_yaw)   # see bigrasp.nets.yaw (frame from S)
        self.enc_vec = PointNetEncoder(in_channels, enc_widths, norm)                    # E1
        self.dec_vec = PointNetDecoder(self.enc_vec.out_channels, 3, dec_widths, norm)   # D3
        self.enc_adj = PointNetEncoder(in_channels, enc_widths, norm)                    # E2
        self.dec_adj = PointNetDecoder(self.enc_adj.out_channels, 1, dec_widths, norm)   # D4

    def predict_vectors(self, points: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        """E1 -> D3: V (B, N, 3), in the caller's frame."""
        p, cs = canonical_points(points, s, self.canonical_yaw)
        return self._vectors(p, s, cs)

    def predict_delta(self, points: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        """E2 -> D4: ΔS (B, N)."""
        return self._delta(canonical_points(points, s, self.canonical_yaw)[0], s)

    def forward(self, points: torch.Tensor, s: torch.Tensor) -> BSPNOutput:
        p, cs = canonical_points(points, s, self.canonical_yaw)   # one frame for both branches
        delta = self._delta(p, s)
        return BSPNOutput(v=self._vectors(p, s, cs), delta=delta, b=s + delta)

    def _vectors(self, p: torch.Tensor, s: torch.Tensor, cs: torch.Tensor | None) -> torch.Tensor:
        local, glob = self.enc_vec.encode(point_features(p, s))
        return from_canonical(self.dec_vec.decode(local, glob), cs)

    def _delta(self, p: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
        local, glob = self.enc_adj.encode(point_features(p, s))
        return self.dec_adj.decode(local, glob)[..., 0]


def bspn_forward_flops(n_points: int, batch: int, in_channels: int = 4) -> int:
    """Forward GEMM FLOPs of one BSPN pass over ``batch`` objects of ``n_points`` points
    at the paper's widths (counting what the implementation computes: the decoders' global half
    once per object)."""
    enc = PointNetEncoder(in_channels).flops_per_point()
    dec_pp = sum(PointNetDecoder(ENCODER_WIDTHS[0] + ENCODER_WIDTHS[-1], m).flops_per_point(
        ENCODER_WIDTHS[0]) for m in (3, 1))
    dec_po = 2 * 2 * ENCODER_WIDTHS[-1] * DECODER_WIDTHS[0]
    return batch * (n_points * (2 * enc + dec_pp) + dec_po)


def bspn_flops_per_step(n_points: int, batch: int, in_channels: int = 4) -> int:
    """FLOPs of one training step (forward + backward ≈ 3x the forward GEMM FLOPs)."""
    return 3 * bspn_forward_flops(n_points, batch, in_channels)
