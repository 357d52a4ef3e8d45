"""Ground-truth saliency correspondence vectors (paper Sec. 3.1, Eq. (1), and Sec. 4.1).

For a right-labelled point x_i the candidates are y_j - x_i for every left-labelled y_j, and
vice versa; up to ``max_per_point`` (1000 in the paper) are drawn at random per point. Vectors
are stored as partner *indices* (the vector is ``points[partner] - points[query]``), which is
exact and ~3x smaller than the vectors themselves.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from bigrasp.errors import InputError
from bigrasp.losses import LEFT, RIGHT


@dataclass
class CorrespondenceSet:
    """GT vector sets of one object: row t is point ``query_idx[t]``, partners ``partner_idx[t]``
    (-1 = padding)."""

    query_idx: np.ndarray    # (M,) int64
    partner_idx: np.ndarray  # (M, K) int64


@dataclass
class PackedCorrespondences:
    """A batch's GT sets, flattened for :func:`bigrasp.losses.correspondence_loss`."""

    batch_idx: torch.Tensor   # (T,) int64
    query_idx: torch.Tensor   # (T,) int64
    partner_idx: torch.Tensor  # (T, K) int64, padding replaced by the query itself
    valid: torch.Tensor       # (T, K) bool

    def vectors(self, points: torch.Tensor) -> torch.Tensor:
        """GT vectors (T, K, 3) from normalised ``points`` (B, N, 3)."""
        q = points[self.batch_idx, self.query_idx]                    # (T, 3)
        p = points[self.batch_idx[:, None], self.partner_idx]         # (T, K, 3)
        return p - q[:, None, :]


def build_correspondences(labels: np.ndarray, *, max_per_point: int = 1000,
                          right_only: bool = False, seed: int = 0) -> CorrespondenceSet:
    """GT vector sets for one object's ``labels`` (N,). ``right_only`` keeps only the
    right-labelled points' sets (ablation baseline 2)."""
    labels = np.asarray(labels)
    if labels.ndim != 1:
        raise InputError("labels", f"expected shape (N,), got {labels.shape}")
    if max_per_point < 1:
        raise InputError("max_per_point", f"must be >= 1, got {max_per_point}")
    rng = np.random.default_rng(seed)
    right, left = np.flatnonzero(labels == RIGHT), np.flatnonzero(labels == LEFT)
    pairs = [(right, left)] if right_only else [(right, left), (left, right)]
    if right.size == 0 or left.size == 0:
        pairs = []
    queries, rows = [], []
    k = min(max_per_point, max([c.size for _, c in pairs], default=0))
    for q, cand in pairs:
        for i in q:
            pick = cand if cand.size <= k else rng.choice(cand, size=k, replace=False)
            row = np.full(k, -1, dtype=np.int64)
            row[: pick.size] = pick
            queries.append(i)
            rows.append(row)
    query = np.asarray(queries, dtype=np.int64)
    partner = np.stack(rows) if rows else np.zeros((0, max(k, 1)), dtype=np.int64)
    return CorrespondenceSet(query, partner)


def pack_correspondences(sets: list[CorrespondenceSet],
                         device: torch.device | str | None = None) -> PackedCorrespondences:
    """Flatten one batch's per-object sets, padding every row to the widest K; on ``device``, or on
    torch's default device (``bigrasp.compute_device.on_device``) when None."""
    k = max([s.partner_idx.shape[1] for s in sets], default=1)
    b_idx, q_idx, p_idx = [], [], []
    for b, s in enumerate(sets):
        m = s.query_idx.size
        pad = np.full((m, k), -1, dtype=np.int64)
        pad[:, : s.partner_idx.shape[1]] = s.partner_idx
        b_idx.append(np.full(m, b, dtype=np.int64))
        q_idx.append(s.query_idx)
        p_idx.append(pad)
    partner = torch.as_tensor(np.concatenate(p_idx) if p_idx else np.zeros((0, k), np.int64))
    query = torch.as_tensor(np.concatenate(q_idx) if q_idx else np.zeros(0, np.int64))
    valid = partner >= 0
    partner = torch.where(valid, partner, query[:, None].expand_as(partner))
    batch = torch.as_tensor(np.concatenate(b_idx) if b_idx else np.zeros(0, np.int64))
    if device is not None:
        batch, query, partner, valid = (t.to(device) for t in (batch, query, partner, valid))
    return PackedCorrespondences(batch, query, partner, valid)
