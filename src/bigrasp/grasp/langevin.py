"""Annealed Langevin search with a Metropolis test over a batch of hand poses (the scheme of
DexGraspNet's synthesis, Wang et al. 2023), as an option of the grasp optimiser.

Each step proposes, for every candidate, the step the optimiser takes anyway (Adam's, the drift,
preconditioned per parameter as DexGraspNet preconditions its gradient by a running RMS) plus
Gaussian noise of each parameter group's step size times ``noise`` * sqrt(T / T0). The proposal's
energy is the forward pass the next step needs anyway, so a step costs what an Adam step costs; the
Metropolis test then keeps the move with probability min(1, exp(-(E' - E) / T)) and otherwise puts
the candidate back where it was, with its gradient there. T falls geometrically from
``temperature`` to ``final_temperature`` over the steps: early, a candidate can climb out of a
poor basin (a palm settled on one side of a handle); at the end the test refuses nearly every move
up and the search ends as a descent. Adam's moments are shared by the kept and the refused moves,
so the walk is not an exact MALA chain (whose preconditioner would have to stay fixed); it is a
stochastic search with a descent's end, as DexGraspNet's is.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import torch


@dataclass
class LangevinConfig:
    """``grasp.study.opt.langevin``: off by default (Adam alone)."""

    enabled: bool = False
    temperature: float = 0.01          # T0, in the energy's units
    final_temperature: float = 0.0001  # T at the last step
    noise: float = 1.0                 # noise std at T0, in units of each group's step size (lr)
    # the Metropolis test on every move; off: annealed Langevin dynamics alone (every move kept)
    metropolis: bool = True

    def validate(self) -> None:
        where = "grasp.study.opt.langevin"
        if not self.temperature > 0 or not 0 < self.final_temperature <= self.temperature:
            raise ValueError(f"{where} needs 0 < final_temperature <= temperature, got "
                             f"{self.final_temperature} and {self.temperature}")
        if not self.noise >= 0:
            raise ValueError(f"{where}.noise must be >= 0, got {self.noise}")


def temperature(cfg: LangevinConfig, step: int, steps: int) -> float:
    """T at ``step`` of ``steps``: ``temperature`` at 0, ``final_temperature`` at steps - 1 and
    after, geometric between."""
    if steps <= 1:
        return cfg.final_temperature
    frac = min(step, steps - 1) / (steps - 1)
    return cfg.temperature * (cfg.final_temperature / cfg.temperature) ** frac


def metropolis_accept(e_new: torch.Tensor, e_old: torch.Tensor, temp: float, u: torch.Tensor) -> torch.Tensor:
    """(n,) bool: u < exp(-(e_new - e_old) / temp) with ``u`` uniform in [0, 1); a move down (or
    level) is always kept, a non-finite proposal never."""
    rise = (e_new - e_old) / temp
    keep = u < torch.exp(-rise.clamp_min(0.0))
    return keep & torch.isfinite(e_new)


class MetropolisWalk:
    """The Metropolis test and the noise of one search over ``leaves`` (tensors (B, d); leaf i
    belongs to pose ``pose_of_leaf[i]``, and its rows map to the energy vector's candidates as
    ``_chains`` says).

    Use, per step: the energy and its backward at the current (proposed) poses, ``test`` (refused
    rows put back, with their energy and gradient), the optimiser's step, ``perturb``; after the
    last step, ``test`` once more without a backward."""

    def __init__(self, leaves: list[torch.Tensor], pose_of_leaf: list[int], cfg: LangevinConfig, steps: int,
                 seed: int) -> None:
        self.leaves, self.pose_of_leaf, self.cfg, self.steps = leaves, pose_of_leaf, cfg, steps
        self.gen = torch.Generator().manual_seed(int(seed) + 7919)   # its own stream: the seeds' draws unchanged
        self.chains: list[torch.Tensor] | None = None
        self.energy: torch.Tensor | None = None
        self.saved: list[tuple[torch.Tensor, torch.Tensor | None]] = []
        self.proposed = self.kept = 0

    def _chains(self, n: int) -> list[torch.Tensor]:
        B = int(self.leaves[0].shape[0])
        n_poses = max(self.pose_of_leaf) + 1
        if n == B * n_poses:        # each pose's rows their own candidates (separate hands)
            return [torch.arange(B) + k * B for k in self.pose_of_leaf]
        if n == B:                  # row b of every pose one candidate (both hands together)
            return [torch.arange(B) for _ in self.pose_of_leaf]
        raise ValueError(f"an energy of {n} values for {n_poses} poses of {B} rows")

    def test(self, step: int, energy: torch.Tensor) -> torch.Tensor:
        """Keep or refuse each candidate's move at ``step``'s temperature; returns the (n,) kept
        energies and leaves the kept poses (and gradients, where present) in the leaves."""
        energy = energy.detach()
        if self.chains is None:
            self.chains = self._chains(int(energy.shape[0]))
        if self.energy is not None and self.cfg.metropolis:
            u = torch.rand(energy.shape, generator=self.gen)
            keep = metropolis_accept(energy, self.energy, temperature(self.cfg, step, self.steps), u)
            self.proposed += int(keep.numel())
            self.kept += int(keep.sum())
            back = ~keep
            with torch.no_grad():
                for leaf, chain, (data, grad) in zip(self.leaves, self.chains, self.saved):
                    rows = back[chain]
                    leaf[rows] = data[rows]
                    if leaf.grad is not None and grad is not None:
                        leaf.grad[rows] = grad[rows]
            energy = torch.where(keep, energy, self.energy)
        self.energy = energy
        if self.cfg.metropolis:       # what a refused move goes back to (nothing is refused without the test)
            self.saved = [(leaf.detach().clone(), None if leaf.grad is None else leaf.grad.clone())
                          for leaf in self.leaves]
        return energy

    def perturb(self, step: int, lrs: list[float]) -> None:
        """Gaussian noise of std noise * lr * sqrt(T / T0) on every leaf (``lrs`` one per leaf)."""
        scale = self.cfg.noise * math.sqrt(temperature(self.cfg, step, self.steps) / self.cfg.temperature)
        if scale <= 0:
            return
        with torch.no_grad():
            for leaf, lr in zip(self.leaves, lrs):
                leaf.add_(torch.randn(leaf.shape, generator=self.gen) * (scale * lr))

    @property
    def acceptance(self) -> float:
        """Share of the proposed moves kept (nan before any test)."""
        return self.kept / self.proposed if self.proposed else float("nan")
