"""BCPN, the bimanual contact point prediction network (paper Sec. 3.3).

A PointNet segmentation network C_theta:(B, P) -> L on concat(P, B) per point, 3 classes
(0 other, 1 right, 2 left). It is trained jointly with an auxiliary BSPN branch (Eq. 9); for
that branch to "assist" the classifier the two must share parameters, so the classifier's
encoder also plays BSPN's E1 (its features feed the correspondence head D3), while E2 -> D4
(the adjusted score) is the branch's own. The auxiliary branch sees the input B as its S. At
inference only the encoder and the classification head run, and the labels are masked by
B >= tau (:func:`mask_labels`).
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

from bigrasp.nets.bspn import BSPNOutput, point_features
from bigrasp.nets.pointnet import (DECODER_WIDTHS, DEFAULT_NORM, ENCODER_WIDTHS, PointNetDecoder,
                                  PointNetEncoder)
from bigrasp.nets.yaw import canonical_points, from_canonical

N_CLASSES = 3
DEFAULT_TAU = 0.5  # the paper gives no value; the middle of [0, 1], below BCACR's tau_c = 0.7


class BCPN(nn.Module):
    def __init__(self, enc_widths: Sequence[int] = ENCODER_WIDTHS,
                 dec_widths: Sequence[int] = DECODER_WIDTHS, norm: str = DEFAULT_NORM,
                 canonical_yaw: bool = False) -> None:
        super().__init__()
        # see bigrasp.nets.yaw. The frame comes from S (``yaw_weights``), the corrected single-hand
        # map, when the caller has it: B is high on *both* hands, so its weighted centroid sits
        # between them and cannot tell the handle side from the other (the YCB mug's handle came
        # out left-handed in a B frame); S marks the right-hand region alone.
        self.canonical_yaw = bool(canonical_yaw)
        c = enc_widths[0] + enc_widths[-1]                                           # 64 + 1024
        self.encoder = PointNetEncoder(4, enc_widths, norm)                          # C_theta, E1
        self.cls_head = PointNetDecoder(c, N_CLASSES, dec_widths, norm)
        self.vec_head = PointNetDecoder(c, 3, dec_widths, norm)                      # aux D3
        self.adj_encoder = PointNetEncoder(4, enc_widths, norm)                      # aux E2
        self.adj_head = PointNetDecoder(c, 1, dec_widths, norm)                      # aux D4

    def predict_logits(self, points: torch.Tensor, b: torch.Tensor,
                       yaw_weights: torch.Tensor | None = None) -> torch.Tensor:
        """Inference path: ``points`` (B, N, 3), ``b`` (B, N) -> logits (B, N, 3); ``yaw_weights``
        (B, N) the map the yaw frame is taken from (S; default ``b``)."""
        p, _ = canonical_points(points, b if yaw_weights is None else yaw_weights, self.canonical_yaw)
        local, glob = self.encoder.encode(point_features(p, b))
        return self.cls_head.decode(local, glob)

    def forward(self, points: torch.Tensor, b: torch.Tensor,
                yaw_weights: torch.Tensor | None = None) -> tuple[torch.Tensor, BSPNOutput]:
        """Training path: (logits (B, N, 3), auxiliary BSPN output with S := b)."""
        p, cs = canonical_points(points, b if yaw_weights is None else yaw_weights, self.canonical_yaw)
        x = point_features(p, b)
        local, glob = self.encoder.encode(x)
        logits = self.cls_head.decode(local, glob)
        v = self.vec_head.decode(local, glob)                                      # (B, N, 3)
        v = from_canonical(v, cs)
        a_local, a_glob = self.adj_encoder.encode(x)
        delta = self.adj_head.decode(a_local, a_glob)[..., 0]                      # (B, N)
        return logits, BSPNOutput(v=v, delta=delta, b=b + delta)


def mask_labels(labels: torch.Tensor, b: torch.Tensor, tau: float = DEFAULT_TAU) -> torch.Tensor:
    """Sec. 3.3: l_i <- l_i * m_i with m_i = [b_i >= tau]."""
    return labels * (b >= tau).to(labels.dtype)


@torch.no_grad()
def _logits(model: BCPN, points, b, s=None) -> tuple[torch.Tensor, torch.Tensor]:
    """(class logits (1, N, 3), B as (1, N)) of one object, in eval mode."""
    model.eval()
    p = torch.as_tensor(np.asarray(points, dtype=np.float32))[None]    # (1, N, 3)
    bb = torch.as_tensor(np.asarray(b, dtype=np.float32))[None]        # (1, N)
    yw = None if s is None else torch.as_tensor(np.asarray(s, dtype=np.float32))[None]
    return model.predict_logits(p, bb, yw), bb


def predict_labels(model: BCPN, points, b, tau: float = DEFAULT_TAU, s=None) -> np.ndarray:
    """Per-point contact labels (N,) in {0, 1, 2} for one object: argmax class masked by B >= tau.
    ``points`` (N, 3), ``b`` (N,) and optionally the corrected single-hand map ``s`` (N,) that
    sets the yaw frame, in the normalised frame (numpy or torch)."""
    logits, bb = _logits(model, points, b, s)
    return mask_labels(logits.argmax(dim=-1), bb, tau)[0].numpy(force=True).astype(np.int64)


def label_probabilities(model: BCPN, points, b, s=None) -> np.ndarray:
    """(N, 3) BCPN's softmax probability of each class (0 other, 1 right, 2 left) per point, before
    any mask; its argmax masked by B >= tau is :func:`predict_labels`."""
    with torch.inference_mode():
        logits, _ = _logits(model, points, b, s)
        return torch.softmax(logits, dim=-1)[0].numpy(force=True).astype(np.float32)
