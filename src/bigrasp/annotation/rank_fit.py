"""Learning-to-rank fit that turns pairwise crowd answers into single-hand saliency s_i in [0, 1].

The paper takes its single-hand saliency S from Lau et al. (2016), who "take a learning-to-rank
method to convert the ranking data to the single hand grasp saliency value for each point"
(Sec. 4.1). Here: a Bradley-Terry model with a graph-Laplacian smoothness prior, i.e. the MAP
scores x minimise

    f(x) = sum_c log(1 + exp(-(x_win(c) - x_lose(c))))  +  lam_smooth/2 x^T L x  +  lam_l2/2 |x|^2

with L the (unit-weight, symmetrised) Laplacian of the k-NN graph of the points, so points that
were never compared still receive the value of their neighbourhood. f is strictly convex; it is
minimised by damped (truncated) Newton steps whose linear systems are solved by Jacobi-
preconditioned conjugate gradients (a direct solve fills in: the uniform pairs are long-range).

Mapping to [0, 1] (interpretation): min-max, s = clip((x - q_lo) / (q_hi - q_lo), 0, 1) with
q_lo, q_hi the ``low_percentile`` / ``high_percentile`` percentiles of x (default 0 and 100, i.e.
plain min-max; the Laplacian prior already tames outliers, and clipping at e.g. the 98th
percentile would saturate whole bodies when the handle is < 2 % of the points). It keeps the
shape of the score distribution (a threshold such as tau = 0.7 keeps its meaning), unlike a
rank transform.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import LinearOperator, cg
from scipy.spatial import cKDTree
from scipy.special import expit
from scipy.stats import spearmanr

from bigrasp.annotation.crowd import Comparisons, CrowdConfig, simulate_comparisons
from bigrasp.annotation.inputs import check_object
from bigrasp.annotation.preferences import latent_preference


@dataclass
class RankFitConfig:
    """Regularisation and solver settings of the Bradley-Terry fit."""

    k_neighbors: int = 8
    lam_smooth: float = 1.0
    lam_l2: float = 1e-3
    max_newton_steps: int = 30
    tol: float = 1e-6
    cg_rtol: float = 1e-3
    cg_maxiter: int = 300
    low_percentile: float = 0.0
    high_percentile: float = 100.0


@dataclass
class SaliencyResult:
    s: np.ndarray          # (N,) float32 single-hand saliency in [0, 1]
    latent: np.ndarray     # (N,) the simulated latent utility (for reporting only)
    n_comparisons: int
    spearman: float        # rank correlation of s with latent (for reporting only)
    scores: np.ndarray = field(repr=False, default=None)  # (N,) raw Bradley-Terry scores


def knn_laplacian(points: np.ndarray, k: int) -> sp.csr_matrix:
    """Combinatorial Laplacian D - W of the symmetrised unit-weight k-NN graph. (N, N)"""
    n = len(points)
    k = min(k, n - 1)
    _, nbr = cKDTree(points).query(points, k=k + 1)  # (N, k+1)
    rows = np.repeat(np.arange(n), k)
    w = sp.coo_matrix((np.ones(n * k), (rows, nbr[:, 1:].ravel())), shape=(n, n)).tocsr()
    w = ((w + w.T) > 0).astype(np.float64)
    return (sp.diags(np.asarray(w.sum(axis=1)).ravel()) - w).tocsr()


def comparison_matrix(comp: Comparisons, n: int) -> sp.csr_matrix:
    """D with D[c, winner] = +1, D[c, loser] = -1, so (D x)_c = x_win - x_lose. (C, N)"""
    c = len(comp)
    rows = np.concatenate([np.arange(c), np.arange(c)])
    cols = np.concatenate([comp.winner, comp.loser])
    vals = np.concatenate([np.ones(c), -np.ones(c)])
    return sp.csr_matrix((vals, (rows, cols)), shape=(c, n))


def _objective(x, dmat, prior) -> float:
    d = dmat @ x
    return float(np.sum(np.logaddexp(0.0, -d)) + 0.5 * x @ (prior @ x))


def fit_bradley_terry(comp: Comparisons, laplacian: sp.csr_matrix, cfg: RankFitConfig) -> np.ndarray:
    """MAP Bradley-Terry scores with Laplacian + L2 prior (module docstring), damped Newton. (N,)"""
    n = laplacian.shape[0]
    dmat = comparison_matrix(comp, n)
    prior = (cfg.lam_smooth * laplacian + cfg.lam_l2 * sp.identity(n, format="csr")).tocsr()
    x = np.zeros(n)
    f = _objective(x, dmat, prior)
    for _ in range(cfg.max_newton_steps):
        d = dmat @ x
        grad = dmat.T @ (-expit(-d)) + prior @ x
        curv = expit(d) * expit(-d)  # (C,) logistic curvature
        hess = (dmat.T @ sp.diags(curv) @ dmat + prior).tocsr()
        jacobi = LinearOperator((n, n), matvec=lambda v, dg=1.0 / hess.diagonal(): dg * v)
        step, _ = cg(hess, -grad, rtol=cfg.cg_rtol, maxiter=cfg.cg_maxiter, M=jacobi)
        decrement = float(-grad @ step)
        t = 1.0
        while t > 1e-4:
            f_new = _objective(x + t * step, dmat, prior)
            if f_new <= f - 0.25 * t * decrement:
                break
            t *= 0.5
        x, f = x + t * step, f_new
        if decrement < cfg.tol * max(1.0, abs(f)):
            break
    return x


def scores_to_saliency(x: np.ndarray, cfg: RankFitConfig) -> np.ndarray:
    """(Percentile-clipped) min-max of the scores to [0, 1] (module docstring). (N,) float32"""
    lo, hi = np.percentile(x, [cfg.low_percentile, cfg.high_percentile])
    if hi - lo < 1e-12:
        return np.full(x.shape, 0.5, dtype=np.float32)
    return np.clip((x - lo) / (hi - lo), 0.0, 1.0).astype(np.float32)


def single_hand_saliency(points, normals, part_ids, category: str, cfg: CrowdConfig | None = None,
                         rng: np.random.Generator | None = None, center=None,
                         fit: RankFitConfig | None = None) -> SaliencyResult:
    """Simulate the crowd on one object and fit s_i in [0, 1] (paper's S, Sec. 3 / 4.1).

    ``rng`` defaults to ``np.random.default_rng(cfg.seed)``; all randomness comes from it.
    """
    cfg = cfg or CrowdConfig()
    fit = fit or RankFitConfig()
    rng = np.random.default_rng(cfg.seed) if rng is None else rng
    pts, nrm, ids, category = check_object(points, normals, part_ids, category)
    latent = latent_preference(pts, nrm, ids, category, center)
    comp = simulate_comparisons(pts, latent, ids, cfg, rng)
    x = fit_bradley_terry(comp, knn_laplacian(pts, fit.k_neighbors), fit)
    s = scores_to_saliency(x, fit)
    rho = float(spearmanr(s, latent).statistic) if np.ptp(s) > 0 else 0.0
    return SaliencyResult(s=s, latent=latent, n_comparisons=len(comp), spearman=rho, scores=x)
