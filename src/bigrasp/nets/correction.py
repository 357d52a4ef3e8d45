"""The correction module CM (paper Sec. 3.2): S = S° + S^c with S^c = CM(P, S°).

A PointNet encoder–decoder (``bigrasp.nets.pointnet``, channels-last) on concat(P, S°) per point.
The decoder's last layer starts at zero, so an untrained CM returns S = S° exactly.

Clamping: training uses the raw sum S° + S^c (so the squared loss of Eq. 2 keeps its gradient
everywhere); :func:`apply_correction` returns S clipped to [0, 1], the range of a saliency map.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

from bigrasp.errors import InputError
from bigrasp.nets.pointnet import DECODER_WIDTHS, ENCODER_WIDTHS, PointNetDecoder, PointNetEncoder
from bigrasp.nets.yaw import canonical_points


class CorrectionModule(nn.Module):
    """(B, N, 3) points, (B, N) S° -> (B, N) S = S° + S^c (unclipped)."""

    def __init__(self, encoder_widths: Sequence[int] = ENCODER_WIDTHS,
                 decoder_widths: Sequence[int] = DECODER_WIDTHS, canonical_yaw: bool = False) -> None:
        super().__init__()
        self.encoder_widths, self.decoder_widths = tuple(encoder_widths), tuple(decoder_widths)
        self.canonical_yaw = bool(canonical_yaw)   # see bigrasp.nets.yaw (frame from S°)
        self.encoder = PointNetEncoder(4, self.encoder_widths)
        self.decoder = PointNetDecoder(self.encoder.out_channels, 1, self.decoder_widths)
        last = [m for m in self.decoder.modules() if isinstance(m, nn.Linear)][-1]
        nn.init.zeros_(last.weight)
        nn.init.zeros_(last.bias)

    def correction(self, points: torch.Tensor, s0: torch.Tensor) -> torch.Tensor:
        """S^c (B, N)."""
        points, _ = canonical_points(points, s0, self.canonical_yaw)
        x = torch.cat([points, s0.unsqueeze(-1)], dim=-1)       # (B, N, 4)
        local, glob = self.encoder.encode(x)                     # (B, N, 64), (B, 1024)
        return self.decoder.decode(local, glob).squeeze(-1)      # (B, N)

    def forward(self, points: torch.Tensor, s0: torch.Tensor) -> torch.Tensor:
        return s0 + self.correction(points, s0)


def apply_correction(model: CorrectionModule, points, s0) -> np.ndarray:
    """S = clip(S° + CM(P, S°), 0, 1) for one cloud in the normalised frame: (N, 3), (N,) -> (N,)."""
    p = np.asarray(points, dtype=np.float32)
    s = np.asarray(s0, dtype=np.float32).reshape(-1)
    if p.ndim != 2 or p.shape[1] != 3 or s.shape[0] != p.shape[0]:
        raise InputError("points", f"expected (N, 3) points and (N,) saliency, got {p.shape}, {s.shape}")
    was_training = model.training
    model.eval()
    with torch.inference_mode():
        out = model(torch.as_tensor(p)[None], torch.as_tensor(s)[None])[0]  # (N,)
    model.train(was_training)
    return out.clamp(0.0, 1.0).numpy(force=True)
