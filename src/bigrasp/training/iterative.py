"""The iterative learning strategy of BSPN (paper Sec. 3.2) and its inference-time twin.

Schedule: from epoch K (0-based, checked at the *start* of an epoch, so the model has trained K
epochs first), every M epochs, at most m times, S^t = B^(t-1) with B computed by the current
model (eval mode, detached, clamped to [0, 1]). Once the first update happened the L_a2
indicator switches to unlabelled points only (psi mode "iteration").

Stop conditions (Sec. 3.2): the mean B of the labelled points (per object, averaged over
objects) >= sigma_s AND the balance distance (Eq. 7 with the hard argmax-B right and left
points, averaged over objects) < sigma_p. They are evaluated on each proposed B before it
replaces S; when both hold the iteration ends for good and S is left as it is.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from bigrasp.losses import LEFT, RIGHT
from bigrasp.nets.bspn import bimanual_map
from bigrasp.physics import balance_distance


def schedule_due(epoch: int, n_done: int, start: int, period: int, max_updates: int) -> bool:
    """True when epoch is K, K+M, K+2M, ... and fewer than m updates were made."""
    if period < 1:
        raise ValueError(f"iteration period M must be >= 1, got {period}")
    return epoch >= start and (epoch - start) % period == 0 and n_done < max_updates


@torch.no_grad()
def hard_balance(points: torch.Tensor, b: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """Eq. (7) with the argmax-B right and left labelled points. ``points`` (B, N, 3), ``b`` and
    ``labels`` (B, N) -> (B,), NaN for an object lacking one hand."""
    out = torch.full((points.shape[0],), float("nan"), dtype=points.dtype)
    for i in range(points.shape[0]):
        r, l_ = labels[i] == RIGHT, labels[i] == LEFT
        if r.any() and l_.any():
            x_r = points[i][r][b[i][r].argmax()]
            x_l = points[i][l_][b[i][l_].argmax()]
            out[i] = balance_distance(x_l, x_r)
    return out


@torch.no_grad()
def stop_metrics(points: torch.Tensor, b: torch.Tensor,
                 labels: torch.Tensor | None) -> tuple[float, float]:
    """(mean labelled B, balance distance) of clamped maps ``b`` (B, N). Without labels
    (inference) the "labelled" set is the salient points B >= 0.5 and the balance is reported
    as 0 (the hands are unknown before BCPN; physics-aware refinement handles balance later)."""
    if labels is None:
        sal = b >= 0.5
        per = [(b[i][sal[i]].mean().item() if sal[i].any() else 0.0) for i in range(b.shape[0])]
        return float(np.mean(per)), 0.0
    lab = labels > 0
    per = [b[i][lab[i]].mean().item() for i in range(b.shape[0]) if lab[i].any()]
    bal = hard_balance(points, b, labels)
    bal = bal[~torch.isnan(bal)]
    return (float(np.mean(per)) if per else 0.0), (bal.mean().item() if bal.numel() else 0.0)


def stop_reached(mean_b: float, balance: float, sigma_s: float, sigma_p: float) -> bool:
    return mean_b >= sigma_s and balance < sigma_p


@dataclass
class IterationState:
    t: int = 0               # updates made so far
    stopped: bool = False    # stop conditions met: no further updates


def maybe_update(epoch: int, state: IterationState, cfg,
                 propose: Callable[[], tuple[torch.Tensor, float, float]]) -> torch.Tensor | None:
    """One scheduling decision. ``propose()`` returns (new S maps, mean labelled B, balance);
    it is only called on a due epoch. Returns the new S maps, or None (not due / stopped)."""
    if state.stopped or not cfg.iterative or not schedule_due(epoch, state.t, cfg.K, cfg.M, cfg.m):
        return None
    maps, mean_b, bal = propose()
    if stop_reached(mean_b, bal, cfg.sigma_s, cfg.sigma_p):
        state.stopped = True
        return None
    state.t += 1
    return maps


def _as_batch(points, s) -> tuple[torch.Tensor, torch.Tensor, bool]:
    p = torch.as_tensor(np.asarray(points, dtype=np.float32)) if not torch.is_tensor(points) else points
    sv = torch.as_tensor(np.asarray(s, dtype=np.float32)) if not torch.is_tensor(s) else s
    single = p.dim() == 2
    return (p[None], sv[None], True) if single else (p, sv, False)


@torch.no_grad()
def replay_chain(chain, final, points, s) -> tuple[torch.Tensor, list[dict]]:
    """The training's iteration replayed (Sec. 3.2, "the same iteration at inference").

    Training made T updates S^t = B^(t-1), each B computed by the model *as it was at that update*
    (M_t); the final model M was then trained on S^T. Applying M alone T+1 times from S^0 is not
    that sequence: M learnt ΔS for inputs whose partner hand had already been lifted, so on a new
    object it lifts little (measured, quick profile: training-time labelled mean B 0.82, final-model
    iteration from S^0 0.13 on the left hand of the *training* objects). Replaying the snapshots
    M_1..M_T, then M, reproduces on every object the chain of maps the training built.
    ``points`` (B, N, 3), ``s`` (B, N) -> (clamped B (B, N), history of {t, mean_b, balance})."""
    history: list[dict] = []
    sv = s
    for t, net in enumerate([*chain, final]):
        net.eval()
        b = bimanual_map(sv, net.predict_delta(points, sv))
        mean_b, bal = stop_metrics(points, b, None)
        history.append({"t": t, "mean_b": mean_b, "balance": bal})
        sv = b
    return b, history


@torch.no_grad()
def iterate_bimanual(model, points, s, cfg, labels=None, chain=()) -> tuple[np.ndarray, list[dict]]:
    """Inference iteration. With ``chain`` (the update-time snapshots the training recorded):
    :func:`replay_chain`. Without (older model sets, hand-made models): B = clamp(S + ΔS(P, S)),
    S <- B, for m updates (none without the iterative strategy); with ``labels`` (evaluation on
    annotated objects) it also ends early when the stop conditions hold. Without labels there is no
    early stop: a label-free stand-in (the mean B of the salient points >= sigma_s) holds after the
    first pass and would stop at once. ``points`` (N, 3) or (B, N, 3),
    ``s`` (N,) or (B, N). Returns (B map, history of {t, mean_b, balance}); without labels
    ``mean_b`` is the mean B of the points with B >= 0.5 and ``balance`` 0 (logging only)."""
    model.eval()
    p, sv, single = _as_batch(points, s)
    if chain and cfg.iterative:
        b, history = replay_chain(chain, model, p, sv)
        return (b[0] if single else b).cpu().numpy(), history
    lab = None if labels is None else torch.as_tensor(np.asarray(labels))
    lab = lab[None] if (lab is not None and single) else lab
    history: list[dict] = []
    for t in range(cfg.m + 1 if cfg.iterative else 1):
        b = bimanual_map(sv, model.predict_delta(p, sv))         # (B, N)
        mean_b, bal = stop_metrics(p, b, lab)
        history.append({"t": t, "mean_b": mean_b, "balance": bal})
        if lab is not None and stop_reached(mean_b, bal, cfg.sigma_s, cfg.sigma_p):
            break
        sv = b
    out = b[0] if single else b
    return out.cpu().numpy(), history


@torch.no_grad()
def vectors_only_saliency(model, points, s) -> np.ndarray:
    """Ablation baseline 1: b_i = s_j, j the point nearest x_i + v_i (E1 -> D3 only)."""
    model.eval()
    p, sv, single = _as_batch(points, s)
    v = model.predict_vectors(p, sv)                             # (B, N, 3)
    j = torch.cdist(p + v, p).argmin(dim=2)                      # (B, N)
    b = torch.gather(sv, 1, j)
    return (b[0] if single else b).cpu().numpy()


def predict_bimanual(model, points, s, cfg, labels=None, chain=()) -> tuple[np.ndarray, list[dict]]:
    """B for a trained BSPN under its training variant (baseline 1 or the iterative model);
    ``chain``: the update-time snapshots (see :func:`replay_chain`)."""
    if cfg.variant_vectors_only:
        return vectors_only_saliency(model, points, s), []
    return iterate_bimanual(model, points, s, cfg, labels, chain)
