"""Physics-aware refinement at test time (paper Sec. 3.4): B_r = B + R until balance < w_r.

For each object a fresh :class:`~bigrasp.nets.refine.RefineMLP` (seeded, last layer zero so R starts
at 0) is optimised with Adam on that object alone. Interpretations chosen:

* **The pair.** x_r = the highest-B_r point with l̂ = 1; x_l = the highest-B_r point with l̂ ≠ 1
  (the paper: "one is labeled right-hand and the other is not labeled right-hand").
* **Where a pair is balanced** (``sites``). By default in bigrasp (``inference.contacts.method=patch``,
  :mod:`bigrasp.hand_contacts`) a pair's balance is Eq. 7 of the centres of the two hand-sized
  contact sets grown around its points, which are the contacts bigrasp outputs, so the balance
  the refinement reaches is the output's; without ``sites`` (``method=kmeans``) it is Eq. 7 of the
  two points, the paper's reading. The measurements quoted below are of the points.
* **Differentiable max.** Each hard argmax is replaced by a softmax over the eligible points'
  B_r / T (temperature T = ``cfg.temperature``; with T ≈ 0.02 a point 0.1 below the max weighs
  e^-5 of it). Two readings, ``cfg.objective``:

  - ``expected_pair`` (default): the *expected* balance of a pair drawn from the two softmaxes,
    J_b = Σ_ij w_r,i w_o,j D(x_r,i, x_o,j), over the ``cfg.candidates`` highest-B_r points of each
    side (the hard argmax is always among them; the top-k choice itself carries no gradient).
    Minimising it moves weight onto pairs that are balanced *as pairs*, so the hard argmax follows.
  - ``soft_pair``: the balance of the expected pair, D(Σ_i w_r,i x_i, Σ_j w_o,j x_j). When B is
    flat near its maximum this is the balance of two region centroids, which can be small while
    the hard pair is far off, and the optimiser then stops improving the hard pair.

  Both tend to the hard balance as T → 0 (tested). Measured on the 80 quick-profile test objects
  (cap 200): ``soft_pair`` reached w_r on 70 of the 78 that can be refined, ending worse than it
  started on some; ``expected_pair`` on all 78, after 1.1 steps on average, with test BCACR
  0.6569 against 0.6576 unrefined over those 78 (with w_r = 0.06 it still reached 77 of 78).
* **Objective.** J = J_b (Eq. 7, normalised frame, origin = p_center)
  + ``cfg.reg`` · mean_i R_i², the regulariser keeping R small so the human-preference map away from
  the chosen pair is not destroyed.
* **Stop rule.** Before each step the balance of the HARD argmax pair is measured; the loop stops
  as soon as it is < w_r (``reached=True``), after ``max_iters`` steps, or (our addition, the
  paper gives only the threshold) once the best hard balance has not improved by ``min_delta`` for
  ``patience`` steps (``reached`` is then False, honestly reported). Measured on 80 quick-profile
  test objects with a cap of 200: patience 60 lost 2 of the 66 objects that reach w_r, 100 lost
  1, 150 none, at 25 % less refinement time; 150 is the default.
  ``iterations`` counts optimiser steps taken. The B_r returned is the one with the best hard
  balance seen (the last one whenever w_r is reached), so a failed refinement never ends worse
  than it started.
* B_r is returned unclipped (R is small, but values may leave [0, 1] slightly); clipping it would
  break ties in the argmax and change the measured pair.
"""
from __future__ import annotations

from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np
import torch

from bigrasp.configs import require_positive
from bigrasp.errors import InputError
from bigrasp.nets.refine import RefineMLP, refine_features
from bigrasp.physics import balance_distance

RIGHT = 1
OTHER = 2      # the side "not labelled right-hand" (the left hand)


@dataclass
class RefineConfig:
    w_r: float = 0.12            # paper: stop when the balance objective < w_r
    max_iters: int = 300
    lr: float = 0.01
    temperature: float = 0.02
    reg: float = 0.1
    hidden: tuple[int, ...] = (64, 64)
    seed: int = 0
    threads: int | None = 1      # torch threads during the loop (None: leave as is); see _threads
    patience: int = 150          # stop after this many steps without a better hard balance; 0 = never
    min_delta: float = 1e-4      # what counts as better
    objective: str = "expected_pair"  # or "soft_pair" (see the module doc)
    candidates: int = 64         # expected_pair: top-k points per side entering the expectation

    def validate(self) -> None:
        require_positive(self, "inference.refine", ("max_iters", "lr", "temperature", "candidates"))
        require_positive(self, "inference.refine", ("w_r", "reg", "patience", "min_delta", "seed"), ("threads",),
                         allow_zero=True)
        if self.objective not in OBJECTIVES:
            raise ValueError(f"inference.refine.objective must be one of {', '.join(OBJECTIVES)}, "
                             f"got {self.objective!r}")
        if not self.hidden or any(h < 1 for h in self.hidden):
            raise ValueError(f"inference.refine.hidden must be a non-empty list of widths >= 1, got {self.hidden}")


@dataclass
class RefineResult:
    b_refined: np.ndarray        # (N,) B_r = B + R
    iterations: int              # optimiser steps taken
    reached: bool                # hard-pair balance < w_r at the end
    balance_before: float        # hard-pair balance of B
    balance_after: float         # hard-pair balance of B_r
    history: list[float] = field(default_factory=list)  # hard-pair balance before each step + final
    pair_before: tuple[int, int] = (-1, -1)  # (right index, other index) of the hard pair of B
    pair_after: tuple[int, int] = (-1, -1)


def hard_pair(b: torch.Tensor, is_right: torch.Tensor, other: torch.Tensor | None = None) -> tuple[int, int]:
    """(index of max-b right point, index of max-b point of ``other``, default the non-right ones)."""
    neg = torch.tensor(-torch.inf, dtype=b.dtype)
    other = ~is_right if other is None else other
    r = int(torch.where(is_right, b, neg).argmax())
    o = int(torch.where(other, b, neg).argmax())
    return r, o


Sites = Callable[[torch.Tensor, int], torch.Tensor]
"""``sites(indices, side) -> (k, 3)``: where a hand anchored at each index acts (side RIGHT or
OTHER). ``None`` means the points themselves (the paper's pair); ``patch_sites`` gives the centres of
the hand-sized contact sets that bigrasp outputs (:mod:`bigrasp.hand_patches`)."""


def _at(points: torch.Tensor, sites: Sites | None, idx, side: int) -> torch.Tensor:
    idx = torch.as_tensor(idx).reshape(-1)
    return points[idx] if sites is None else sites(idx, side)


def patch_sites(patches) -> Sites:
    """Sites at the centres of :class:`~bigrasp.hand_patches.HandPatches` sets (constants: the
    gradient flows through the pair's weights, as it does for points)."""
    def sites(idx: torch.Tensor, side: int) -> torch.Tensor:
        return torch.as_tensor(patches.centres(idx.numpy(force=True), side), dtype=torch.float32)
    return sites


def hard_balance(points: torch.Tensor, b: torch.Tensor, is_right: torch.Tensor,
                 sites: Sites | None = None, other: torch.Tensor | None = None) -> float:
    r, o = hard_pair(b, is_right, other)
    return float(balance_distance(_at(points, sites, o, OTHER)[0], _at(points, sites, r, RIGHT)[0]))


def _top(b: torch.Tensor, mask: torch.Tensor, k: int) -> torch.Tensor:
    neg = torch.tensor(-torch.inf, dtype=b.dtype)
    return torch.where(mask, b, neg).topk(min(k, int(mask.sum()))).indices


def soft_balance(points: torch.Tensor, b: torch.Tensor, is_right: torch.Tensor, t: float,
                 sites: Sites | None = None, candidates: int = 64, other: torch.Tensor | None = None
                 ) -> torch.Tensor:
    """Eq. 7 on the soft-argmax pair (differentiable in b); over every point of a side with point
    sites, over its top ``candidates`` with other sites (whose centres cost a search each)."""
    other = ~is_right if other is None else other
    if sites is None:
        neg = torch.tensor(-torch.inf, dtype=b.dtype)
        w_r = torch.softmax(torch.where(is_right, b, neg) / t, dim=0)   # (N,)
        w_o = torch.softmax(torch.where(other, b, neg) / t, dim=0)      # (N,)
        return balance_distance(w_o @ points, w_r @ points)
    ir, io = _top(b, is_right, candidates), _top(b, other, candidates)
    w_r, w_o = torch.softmax(b[ir] / t, dim=0), torch.softmax(b[io] / t, dim=0)
    return balance_distance(w_o @ sites(io, OTHER), w_r @ sites(ir, RIGHT))


def expected_pair_balance(points: torch.Tensor, b: torch.Tensor, is_right: torch.Tensor, t: float,
                          candidates: int = 64, sites: Sites | None = None,
                          other: torch.Tensor | None = None) -> torch.Tensor:
    """Expected Eq. 7 balance of a pair drawn from softmax(b / t) over the top-``candidates``
    right-labelled points and, independently, the top-``candidates`` other points."""
    ir, io = _top(b, is_right, candidates), _top(b, ~is_right if other is None else other, candidates)
    w_r = torch.softmax(b[ir] / t, dim=0)                          # (kr,)
    w_o = torch.softmax(b[io] / t, dim=0)                          # (ko,)
    d = balance_distance(_at(points, sites, io, OTHER)[:, None, :],
                         _at(points, sites, ir, RIGHT)[None, :, :])  # (ko, kr)
    return w_o @ d @ w_r


OBJECTIVES = ("expected_pair", "soft_pair")


def _check(points, b, labels) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    p = torch.as_tensor(np.asarray(points, dtype=np.float32))
    bt = torch.as_tensor(np.asarray(b, dtype=np.float32).reshape(-1))
    lab = torch.as_tensor(np.asarray(labels).reshape(-1).astype(np.int64))
    if p.ndim != 2 or p.shape[1] != 3 or bt.shape[0] != p.shape[0] or lab.shape[0] != p.shape[0]:
        raise InputError("refinement", "points (N, 3), saliency (N,) and labels (N,) must match")
    if not ((lab >= 0) & (lab <= 2)).all():
        raise InputError("labels", "labels must be in {0, 1, 2}")
    is_right = lab == RIGHT
    if not is_right.any() or is_right.all():
        raise InputError("labels", "refinement needs at least one right and one non-right point")
    return p, bt, lab


def _new_model(cfg: RefineConfig) -> RefineMLP:
    with torch.random.fork_rng(devices=[]):  # seeded init without touching the global RNG
        torch.manual_seed(cfg.seed)
        return RefineMLP(cfg.hidden)


@contextmanager
def _threads(n: int | None):
    """Temporarily set torch's intra-op threads. Each step is a tiny MLP on N points, where thread
    synchronisation costs more than it saves (measured: 1 thread several times faster than 2 on
    a loaded 2-core machine)."""
    old = torch.get_num_threads()
    if n is not None:
        torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(old)


def _stalled(history: list[float], cfg: RefineConfig) -> bool:
    """No hard balance in the last ``patience`` steps beat the best before them by ``min_delta``."""
    k = cfg.patience
    if k <= 0 or len(history) <= k:
        return False
    return min(history[-k:]) > min(history[:-k]) - cfg.min_delta


def refine_saliency(points, b, labels_pred, cfg: RefineConfig | None = None,
                    sites: Sites | None = None, right_anchor: int | None = None) -> RefineResult:
    """Optimise R per object until the hard-pair balance < w_r (Sec. 3.4; rules in module doc).

    ``points`` must be in the normalised frame (origin = centre of mass), as w_r is. With ``sites``
    (e.g. :func:`patch_sites`) the balance of a pair is measured where its hands act, not at its
    two points: the stop rule, the objective and ``balance_*`` all use them. With ``right_anchor``
    the pair's right point is that point throughout and only the other one moves.
    """
    cfg = cfg or RefineConfig()
    if cfg.objective not in OBJECTIVES:
        raise InputError("inference.refine.objective", f"{cfg.objective!r} is not one of {OBJECTIVES}")
    p, bt, lab = _check(points, b, labels_pred)
    is_right = lab == RIGHT
    other = ~is_right
    if right_anchor is not None:
        if not is_right[int(right_anchor)]:
            raise InputError("refinement", f"the pinned right point {right_anchor} is not labelled right-hand")
        is_right = torch.zeros_like(is_right)
        is_right[int(right_anchor)] = True
    model = _new_model(cfg)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    feats = refine_features(p, bt, lab)                         # (N, 7)
    history: list[float] = []
    best = bt
    it = 0
    with torch.enable_grad(), _threads(cfg.threads):
        while True:
            r = model(feats)                                    # (N,)
            b_r = bt + r
            history.append(hard_balance(p, b_r.detach(), is_right, sites, other))
            if history[-1] <= min(history):
                best = b_r.detach()
            if history[-1] < cfg.w_r or it >= cfg.max_iters or _stalled(history, cfg):
                break
            if cfg.objective == "expected_pair":
                j_b = expected_pair_balance(p, b_r, is_right, cfg.temperature, cfg.candidates, sites, other)
            else:
                j_b = soft_balance(p, b_r, is_right, cfg.temperature, sites, cfg.candidates, other)
            loss = j_b + cfg.reg * (r * r).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            it += 1
    after = min(history)
    return RefineResult(
        b_refined=best.numpy(force=True).astype(np.float32), iterations=it, reached=after < cfg.w_r,
        balance_before=history[0], balance_after=after, history=history,
        pair_before=hard_pair(bt, is_right, other), pair_after=hard_pair(best, is_right, other))
