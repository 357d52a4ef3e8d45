"""The paper's loss functions, one function per equation (Sec. 3.2-3.3).

All functions accept a leading batch dimension or none: saliency/labels ``(..., N)``, points and
vectors ``(..., N, 3)``. The 1/N means of the paper are taken over every point of every object
(i.e. ``mean`` over all leading dims and N), so a loss is comparable across batch sizes.
Labels: 0 other, 1 right hand, 2 left hand.
"""
from __future__ import annotations

import torch

RIGHT = 1
LEFT = 2


def correction_loss(s: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """Eq. (2), L_correct = 1/N (sum_i E_g (s_i - 1)^2 + sum_i E_n s_i^2).

    E_g selects right-hand points (l = 1), E_n the others (l in {0, 2}). ``s`` is the corrected
    single-hand saliency S = S^o + S^c, ``(..., N)``.
    """
    right = (labels == RIGHT).to(s.dtype)
    per_point = right * (s - 1.0) ** 2 + (1.0 - right) * s ** 2   # (..., N)
    return per_point.mean()


def correspondence_loss(
    v: torch.Tensor, gt_vectors: torch.Tensor, gt_valid: torch.Tensor,
    batch_idx: torch.Tensor, query_idx: torch.Tensor,
) -> torch.Tensor:
    """Eq. (3), L_c = 1/N sum_i phi(x_i) (v_i - v̂_i)^2.

    ``v`` (B, N, 3) predicted vectors. The ground truth of a labelled point is a *set* of vectors
    (Sec. 4.1, up to 1000 per point), packed as ``gt_vectors`` (T, K, 3) with ``gt_valid`` (T, K)
    for the T labelled points ``(batch_idx[t], query_idx[t])``. Interpretation: v̂_i is the member
    of the set nearest to v_i, so L_c asks v_i to land x_i + v_i on *some* annotated partner point
    (a regression to one random member would pull every v_i to the set mean, which for a curved
    region points into the object's interior). phi is implicit: only points with a GT set (the
    rows T) contribute; the 1/N mean runs over all B*N points as in the paper.
    """
    pred = v[batch_idx, query_idx]                                  # (T, 3)
    d2 = ((pred[:, None, :] - gt_vectors) ** 2).sum(-1)             # (T, K)
    d2 = torch.where(gt_valid, d2, torch.full_like(d2, float("inf")))
    nearest = d2.min(dim=1).values                                  # (T,)
    nearest = torch.where(torch.isfinite(nearest), nearest, torch.zeros_like(nearest))
    return nearest.sum() / (v.shape[0] * v.shape[1])


@torch.no_grad()
def find_partners(points: torch.Tensor, v: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """Partner index j(i) for Eq. (4): the opposite-hand labelled point nearest to x_i + v_i.

    ``points``/``v`` (B, N, 3), ``labels`` (B, N). Returns (B, N) int64, -1 where x_i is unlabelled
    or its object has no point of the opposite hand. Chosen by argmin, so no gradient flows
    through v in L_a1 (v is trained by L_c alone; L_a1 trains ΔS).
    """
    out = torch.full(labels.shape, -1, dtype=torch.long, device=labels.device)
    for b in range(points.shape[0]):
        for hand, other in ((RIGHT, LEFT), (LEFT, RIGHT)):
            q = torch.nonzero(labels[b] == hand).squeeze(1)         # (Q,)
            c = torch.nonzero(labels[b] == other).squeeze(1)        # (C,)
            if q.numel() == 0 or c.numel() == 0:
                continue
            target = points[b, q] + v[b, q]                         # (Q, 3)
            nearest = torch.cdist(target, points[b, c]).argmin(dim=1)
            out[b, q] = c[nearest]
    return out


LA1_MODES = ("symmetric", "lift")
LA1_NORMS = ("points", "partnered")


def adjustment_loss_a1(b: torch.Tensor, partner_idx: torch.Tensor, mode: str = "symmetric",
                       norm: str = "points") -> torch.Tensor:
    """Eq. (4), L_a1 = 1/N sum_i phi(x_i) (b_i - b_j)^2, with j = ``partner_idx`` from
    :func:`find_partners` (phi(x_i) = 1 where a partner exists). ``b`` (B, N).

    ``mode="symmetric"`` is the equation as printed: the gradient reaches both b_i and b_j, so a
    pair can agree by *lowering* its salient member. Measured on our data that is what happens: once
    the iteration phase frees the right-hand points from L_a2 (psi = [l = 0]), S^t = B^(t-1)
    compounds the drop and the labelled mean B falls 0.38 -> 0.22 in three updates (quick profile).
    ``mode="lift"`` is the reading that makes the method do what Sec. 3.2 says it is for (carry the
    single-hand saliency of one hand's region over to its partner region): the target of each pair
    is the larger of the two values, held fixed, so only the lower member moves, upwards:
    (b_i - sg(max(b_i, b_j)))^2. Both readings have the same minimisers (b_i = b_j on every pair).

    ``norm="points"`` is the printed 1/N: the mean over all N points, so an object's pull is
    proportional to the share of its points that are annotated. ``norm="partnered"`` takes the mean
    over each object's points with a partner (phi = 1), then over the objects that have any: every
    object's hand regions pull equally hard, however small. Why (measured, quick profile, 48
    training objects): with 1/N a pan's left-hand region (3 % of its points, against ~6 % for a mug
    and 65 % for a tool's right hand) never rose -- left-hand coverage 0.00 on the *training* pans,
    train BCACR 0.78 -- because L_a2 holds its many unannotated neighbours at S ~ 0 with weight
    1.5 and a PointNet cannot separate the two sharply. The minimisers are the same (b_i = b_j on
    every pair); only the balance against L_a2 changes.
    """
    if mode not in LA1_MODES:
        raise ValueError(f"L_a1 mode must be one of {LA1_MODES}, got {mode!r}")
    if norm not in LA1_NORMS:
        raise ValueError(f"L_a1 norm must be one of {LA1_NORMS}, got {norm!r}")
    has = partner_idx >= 0                                          # (B, N)
    b_j = torch.gather(b, 1, partner_idx.clamp(min=0))              # (B, N)
    if mode == "lift":
        b_j = torch.maximum(b, b_j).detach()
    diff2 = torch.where(has, (b - b_j) ** 2, torch.zeros_like(b))
    if norm == "points":
        return diff2.mean()
    count = has.sum(dim=-1)                                         # (B,)
    per_object = diff2.sum(dim=-1) / count.clamp(min=1)
    ok = (count > 0).to(b.dtype)
    return (per_object * ok).sum() / ok.sum().clamp(min=1.0)


PSI_MODES = ("base", "iteration", "none")


def psi_mask(labels: torch.Tensor, mode: str = "base") -> torch.Tensor:
    """Indicator psi of Eq. (5): "base" l in {0, 1}; "iteration" l = 0 (Sec. 3.2, iteration
    phase); "none" all points (ablation baseline 4, Eq. (5) without psi)."""
    if mode == "base":
        return (labels == 0) | (labels == RIGHT)
    if mode == "iteration":
        return labels == 0
    if mode == "none":
        return torch.ones_like(labels, dtype=torch.bool)
    raise ValueError(f"psi mode must be one of {PSI_MODES}, got {mode!r}")


def adjustment_loss_a2(b: torch.Tensor, s: torch.Tensor, labels: torch.Tensor,
                       psi: str = "base") -> torch.Tensor:
    """Eq. (5), L_a2 = 1/N sum_i psi(x_i) (b_i - s_i)^2; ``psi`` selects the indicator (see
    :func:`psi_mask`). ``b``, ``s``, ``labels`` (..., N)."""
    m = psi_mask(labels, psi).to(b.dtype)
    return (m * (b - s) ** 2).mean()


def adjustment_loss(b: torch.Tensor, s: torch.Tensor, labels: torch.Tensor,
                    partner_idx: torch.Tensor, *, psi: str = "base", lambda1: float = 1.0,
                    lambda2: float = 1.5, use_la2: bool = True, la1_mode: str = "symmetric",
                    la1_norm: str = "points") -> torch.Tensor:
    """Eq. (6), L_a = lambda1 L_a1 + lambda2 L_a2 (lambda1 = 1, lambda2 = 1.5).
    ``use_la2=False`` drops L_a2 (ablation baseline 3); ``la1_mode`` and ``la1_norm`` see
    :func:`adjustment_loss_a1`."""
    la = lambda1 * adjustment_loss_a1(b, partner_idx, la1_mode, la1_norm)
    if use_la2:
        la = la + lambda2 * adjustment_loss_a2(b, s, labels, psi)
    return la


def soft_hand_point(points: torch.Tensor, b: torch.Tensor, mask: torch.Tensor,
                    temperature: float) -> torch.Tensor:
    """Differentiable "highest-B point" of a hand: softmax(b / T) over ``mask``-ed points,
    weighting their positions. ``points`` (B, N, 3), ``b``/``mask`` (B, N) -> (B, 3). As T -> 0 it
    is the argmax point of Eq. (7); for T > 0 the gradient moves saliency inside the region."""
    logits = torch.where(mask, b / temperature, torch.full_like(b, float("-inf")))
    w = torch.softmax(logits, dim=1)                                # (B, N)
    w = torch.nan_to_num(w, nan=0.0)                                # objects without that hand
    return (w[..., None] * points).sum(1)


def physics_balance_loss(points: torch.Tensor, b: torch.Tensor, labels: torch.Tensor, *,
                         temperature: float = 0.05, center: torch.Tensor | None = None
                         ) -> torch.Tensor:
    """Eq. (7), L_p = D(x_c - p_center, G): horizontal distance of the midpoint x_c of the
    highest-B left point x_l and highest-B right point x_r from the gravity line (-z) through
    ``center`` (default origin = the normalised frame's p_center).

    The argmax is replaced by a softmax(b / ``temperature``)-weighted position per hand
    (:func:`soft_hand_point`) so the loss is differentiable in b. Averaged over the objects of
    the batch that have both hands labelled (0 if none). ``points`` (B, N, 3), ``b`` (B, N).
    """
    from bigrasp.physics import balance_distance

    right, left = labels == RIGHT, labels == LEFT
    x_r = soft_hand_point(points, b, right, temperature)            # (B, 3)
    x_l = soft_hand_point(points, b, left, temperature)             # (B, 3)
    d = balance_distance(x_l, x_r, center)                          # (B,)
    ok = (right.any(1) & left.any(1)).to(b.dtype)
    return (d * ok).sum() / ok.sum().clamp(min=1.0)


def total_loss(l_c: torch.Tensor, l_a: torch.Tensor, l_p: torch.Tensor, *,
               w1: float = 1.0, w2: float = 1.0, w3: float = 2.0) -> torch.Tensor:
    """Eq. (8), L_total = w1 L_c + w2 L_a + w3 L_p (w1 = 1, w2 = 1, w3 = 2)."""
    return w1 * l_c + w2 * l_a + w3 * l_p


def classify_loss(logits: torch.Tensor, labels: torch.Tensor, l_total: torch.Tensor, *,
                  w4: float = 1.5, class_weights: torch.Tensor | None = None) -> torch.Tensor:
    """Eq. (9), L_classify = w4 CE(l, l̂) + L_total (w4 = 1.5).

    ``logits`` (B, N, 3), ``labels`` (B, N). ``class_weights`` (3,) optionally reweights the
    cross-entropy against the imbalance of few labelled points (a weighted mean, so with
    ``None`` it is exactly the paper's 1/N mean)."""
    ce = torch.nn.functional.cross_entropy(
        logits.reshape(-1, logits.shape[-1]), labels.reshape(-1), weight=class_weights)
    return w4 * ce + l_total
