"""Simulated crowd workers answering pairwise "which would you rather grasp?" questions.

Follows the collection protocol of Lau et al. (2016) that produced the paper's single-hand
saliency data (Sec. 4.1): a worker sees two surface points and picks the one they would rather
grasp with one hand. Pairs are drawn partly uniformly over the surface and partly among nearby
points (Lau et al. also asked about close pairs so that fine ordering is learned).

Choice model (Thurstone case V): worker w has their own utility
u_wi = latent_i + delta_w[part_i], delta_w ~ N(0, part_weight_sd) per part (a personal taste per
part), and picks i over j iff u_wi + e_i > u_wj + e_j with e ~ N(0, noise_sd). A careless
answer (probability careless_rate) is a fair coin flip.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from bigrasp.errors import InputError
from bigrasp.objects.parts import PART_NAMES


@dataclass
class CrowdConfig:
    """The simulated crowd. Defaults: 30 workers as in the paper's user study (Sec. 1)."""

    n_workers: int = 30
    comparisons_per_worker: int = 200
    noise_sd: float = 0.08         # per-answer perception noise on the utility
    part_weight_sd: float = 0.05   # per-worker, per-part offset of the utility
    careless_rate: float = 0.05    # share of answers that are coin flips
    local_pair_fraction: float = 0.5  # share of pairs drawn among nearby points
    local_k: int = 16              # "nearby" = among the local_k nearest neighbours
    seed: int = 0

    def __post_init__(self) -> None:
        if self.n_workers < 1 or self.comparisons_per_worker < 1:
            raise InputError("config crowd", f"crowd.n_workers and crowd.comparisons_per_worker must be >= 1, got {self.n_workers} and "
                                              f"{self.comparisons_per_worker}")
        if not (0.0 <= self.careless_rate <= 1.0 and 0.0 <= self.local_pair_fraction <= 1.0):
            raise InputError("config crowd", "crowd.careless_rate and crowd.local_pair_fraction must be in [0, 1]")
        if self.seed < 0:
            raise InputError("config crowd", f"crowd.seed must be >= 0, got {self.seed}")
        if self.noise_sd < 0 or self.part_weight_sd < 0 or self.local_k < 1:
            raise InputError("config crowd", "crowd.noise_sd and crowd.part_weight_sd must be >= 0 and crowd.local_k >= 1")


@dataclass
class Comparisons:
    """Pairwise answers: for each c, worker[c] preferred point winner[c] over loser[c]."""

    winner: np.ndarray  # (C,) int64
    loser: np.ndarray   # (C,) int64
    worker: np.ndarray  # (C,) int64

    def __len__(self) -> int:
        return int(self.winner.shape[0])


def sample_pairs(points: np.ndarray, n_pairs: int, cfg: CrowdConfig, rng: np.random.Generator):
    """Draw (i, j) index pairs, i != j: a local_pair_fraction share among k-NN, rest uniform."""
    n = len(points)
    i = rng.integers(0, n, n_pairs)
    j = rng.integers(0, n - 1, n_pairs)
    j = j + (j >= i)  # uniform over the other points
    local = rng.random(n_pairs) < cfg.local_pair_fraction
    if np.any(local):
        k = min(cfg.local_k, n - 1)
        _, nbr = cKDTree(points).query(points[i[local]], k=k + 1)  # (L, k+1), column 0 = itself
        pick = rng.integers(1, k + 1, int(local.sum()))
        j[local] = nbr[np.arange(len(pick)), pick]
    return i, j


def worker_choices(latent, part_ids, i, j, worker, cfg: CrowdConfig, rng) -> np.ndarray:
    """True where the worker picks i over j (Thurstone choice with careless coin flips). (C,)"""
    delta = rng.normal(0.0, cfg.part_weight_sd, (cfg.n_workers, len(PART_NAMES) + 1))  # (W, P+1)
    groups = part_ids + 1  # unknown part shares group 0
    u_i = latent[i] + delta[worker, groups[i]]
    u_j = latent[j] + delta[worker, groups[j]]
    noise = rng.normal(0.0, cfg.noise_sd, (2, len(i)))
    picks_i = u_i + noise[0] > u_j + noise[1]
    careless = rng.random(len(i)) < cfg.careless_rate
    coin = rng.random(len(i)) < 0.5
    return np.where(careless, coin, picks_i)


def simulate_comparisons(points, latent, part_ids, cfg: CrowdConfig, rng: np.random.Generator) -> Comparisons:
    """All workers' answers on freshly sampled pairs; worker w answers comparisons_per_worker."""
    points = np.asarray(points, dtype=np.float64)
    n_pairs = cfg.n_workers * cfg.comparisons_per_worker
    i, j = sample_pairs(points, n_pairs, cfg, rng)
    worker = np.repeat(np.arange(cfg.n_workers, dtype=np.int64), cfg.comparisons_per_worker)
    picks_i = worker_choices(np.asarray(latent, np.float64), np.asarray(part_ids, np.int64), i, j, worker, cfg, rng)
    winner = np.where(picks_i, i, j).astype(np.int64)
    loser = np.where(picks_i, j, i).astype(np.int64)
    return Comparisons(winner=winner, loser=loser, worker=worker)
