"""The annealed Langevin search with a Metropolis test (``bigrasp.grasp.langevin``), on energies
with known minima and on the grasp optimiser's box."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch
import trimesh

from bigrasp.grasp.langevin import LangevinConfig, MetropolisWalk, metropolis_accept, temperature
from bigrasp.grasp.optimise import _run_adam, optimise_hand_candidates, optimise_hands_candidates
from bigrasp.grasp.problem import GraspOptConfig, object_surface

HOT = LangevinConfig(enabled=True, temperature=1.0, final_temperature=0.001, noise=8.0)


def test_the_temperature_falls_geometrically_from_the_first_to_the_last_step():
    cfg = LangevinConfig(temperature=0.1, final_temperature=0.001)
    assert temperature(cfg, 0, 101) == pytest.approx(0.1)
    assert temperature(cfg, 50, 101) == pytest.approx(0.01)
    assert temperature(cfg, 100, 101) == pytest.approx(0.001)
    assert temperature(cfg, 101, 101) == pytest.approx(0.001)   # the test after the last step


def test_metropolis_keeps_every_move_down_a_move_up_with_probability_exp_minus_rise_over_t():
    old = torch.zeros(5)
    new = torch.tensor([-1.0, 0.0, 0.5, 0.5, float("nan")])
    u = torch.tensor([0.99, 0.99, np.exp(-0.5) - 1e-3, np.exp(-0.5) + 1e-3, 0.0])
    assert metropolis_accept(new, old, 1.0, u).tolist() == [True, True, True, False, False]


def test_a_refused_move_puts_the_candidate_back_with_its_energy_and_gradient():
    x = torch.tensor([[0.0], [0.0]], requires_grad=True)
    walk = MetropolisWalk([x], [0], replace(HOT, temperature=1e-6, final_temperature=1e-6), steps=3, seed=0)
    x.grad = torch.tensor([[1.0], [2.0]])
    walk.test(0, torch.tensor([1.0, 1.0]))
    with torch.no_grad():
        x.copy_(torch.tensor([[0.5], [-0.5]]))         # candidate 0 climbs, candidate 1 descends
    x.grad = torch.tensor([[9.0], [9.0]])
    kept = walk.test(1, torch.tensor([5.0, 0.5]))
    assert x.detach()[:, 0].tolist() == [0.0, -0.5]
    assert x.grad[:, 0].tolist() == [1.0, 9.0]
    assert kept.tolist() == [1.0, 0.5] and walk.acceptance == 0.5


def test_candidates_map_to_the_rows_of_their_own_pose_or_of_every_pose():
    a, b = torch.zeros(3, 2), torch.zeros(3, 4)
    walk = MetropolisWalk([a, b, a, b], [0, 0, 1, 1], HOT, steps=2, seed=0)
    assert [c.tolist() for c in walk._chains(6)] == [[0, 1, 2], [0, 1, 2], [3, 4, 5], [3, 4, 5]]
    assert [c.tolist() for c in walk._chains(3)] == [[0, 1, 2]] * 4
    with pytest.raises(ValueError, match="5 values"):
        walk._chains(5)


class _Line:
    """One leaf x (B, 1) as the optimiser's poses give their parameter groups."""

    def __init__(self, start: float, count: int) -> None:
        self.x = torch.full((count, 1), start, requires_grad=True)

    def groups(self, cfg, joints_only=False):
        return [{"params": [self.x], "lr": cfg.lr}]


def _double_well(x: torch.Tensor) -> torch.Tensor:
    """(x^2 - 1)^2 + 0.3 x: a shallow minimum near x = 0.96 (E 0.29), the deep one near
    x = -1.04 (E -0.31), a barrier of about 0.7 between."""
    return ((x ** 2 - 1) ** 2 + 0.3 * x)[:, 0]


def test_the_search_leaves_a_shallow_minimum_that_adam_stays_in():
    ends = {}
    for name, lang in (("adam", LangevinConfig()), ("langevin", HOT)):
        line = _Line(0.96, 256)
        _run_adam([line], lambda search: _double_well(line.x), GraspOptConfig(steps=200, lr=0.05, langevin=lang))
        ends[name] = line.x.detach()
    assert (ends["adam"] > 0).all()                                   # descent stays where it started
    assert (ends["langevin"] < 0).float().mean() > 0.25               # a share crossed the barrier
    assert _double_well(ends["langevin"]).mean() < _double_well(ends["adam"]).mean() - 0.1
    near = torch.minimum((ends["langevin"] - 0.96).abs(), (ends["langevin"] + 1.04).abs())
    assert (near < 0.05).float().mean() > 0.95                        # and each ends in a minimum


@pytest.fixture(scope="module")
def box():
    half = np.array([0.04, 0.1, 0.04])
    mesh = trimesh.creation.box(extents=2 * half)
    pts = object_surface(mesh, GraspOptConfig()).points
    patch = lambda y: pts[(np.abs(pts[:, 1] - y) < 1e-9) & (np.linalg.norm(pts[:, [0, 2]], axis=1) < 0.03)]  # noqa: E731
    return mesh, patch(-half[1]), patch(half[1])


def test_the_optimiser_with_the_search_is_deterministic_and_differs_from_adam(box):
    mesh, left, right = box
    cfg = GraspOptConfig(n_init=8, steps=20, top_k=2)
    lang = replace(cfg, langevin=replace(HOT, temperature=0.3, final_temperature=0.003, noise=1.0))
    a = optimise_hand_candidates("right", right, mesh, lang)[0]
    b = optimise_hand_candidates("right", right, mesh, lang)[0]
    plain = optimise_hand_candidates("right", right, mesh, cfg)[0]
    assert [g.energy for g in a] == [g.energy for g in b]
    assert np.allclose(a[0].joints, b[0].joints) and np.allclose(a[0].position, b[0].position)
    assert not np.allclose(a[0].position, plain[0].position)
    (gl, _), (gr, _) = optimise_hands_candidates(left, right, mesh, lang)    # both hands' rows their own
    assert len(gl) == len(gr) == 2 and all(np.isfinite(g.energy) for g in gl + gr)
    assert {g.seed for g in a + gl + gr} == {0}                             # each candidate knows its batch
    assert {g.seed for g in optimise_hand_candidates("right", right, mesh, replace(cfg, seed=3))[0]} == {3}


def test_bad_search_settings_are_named():
    with pytest.raises(ValueError, match="grasp.study.opt.langevin"):
        LangevinConfig(enabled=True, temperature=0.01, final_temperature=0.1).validate()
    with pytest.raises(ValueError, match="noise"):
        LangevinConfig(noise=-1.0).validate()
