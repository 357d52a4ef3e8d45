import numpy as np
import pytest

from bigrasp.annotation.crowd import CrowdConfig, sample_pairs, simulate_comparisons
from bigrasp.errors import InputError


def _line(n=400):
    pts = np.stack([np.linspace(0, 1, n), np.zeros(n), np.zeros(n)], 1)
    return pts, np.linspace(0, 1, n), np.zeros(n, dtype=np.int64)


def test_shapes_and_workers():
    pts, latent, ids = _line()
    cfg = CrowdConfig(n_workers=7, comparisons_per_worker=11)
    comp = simulate_comparisons(pts, latent, ids, cfg, np.random.default_rng(0))
    assert len(comp) == 77
    assert np.all(comp.winner != comp.loser)
    assert np.array_equal(np.bincount(comp.worker), np.full(7, 11))


def test_noiseless_workers_always_pick_the_higher_latent():
    pts, latent, ids = _line()
    cfg = CrowdConfig(noise_sd=0.0, part_weight_sd=0.0, careless_rate=0.0)
    comp = simulate_comparisons(pts, latent, ids, cfg, np.random.default_rng(1))
    assert np.all(latent[comp.winner] > latent[comp.loser])


def test_careless_workers_are_coin_flips():
    pts, latent, ids = _line()
    cfg = CrowdConfig(noise_sd=0.0, careless_rate=1.0, comparisons_per_worker=400)
    comp = simulate_comparisons(pts, latent, ids, cfg, np.random.default_rng(2))
    agree = np.mean(latent[comp.winner] > latent[comp.loser])
    assert abs(agree - 0.5) < 0.02


def test_noise_reduces_agreement_monotonically():
    pts, latent, ids = _line()
    agree = []
    for sd in (0.01, 0.1, 1.0):
        comp = simulate_comparisons(pts, latent, ids, CrowdConfig(noise_sd=sd, careless_rate=0.0),
                                    np.random.default_rng(3))
        agree.append(np.mean(latent[comp.winner] > latent[comp.loser]))
    assert agree[0] > agree[1] > agree[2] > 0.5


def test_local_pairs_are_neighbours():
    pts, _, _ = _line(1000)
    cfg = CrowdConfig(local_pair_fraction=1.0, local_k=5)
    i, j = sample_pairs(pts, 500, cfg, np.random.default_rng(4))
    assert np.all(i != j)
    assert np.max(np.abs(i - j)) <= 5  # on a line the k nearest lie within k indices


def test_same_seed_same_comparisons():
    pts, latent, ids = _line()
    a = simulate_comparisons(pts, latent, ids, CrowdConfig(), np.random.default_rng(5))
    b = simulate_comparisons(pts, latent, ids, CrowdConfig(), np.random.default_rng(5))
    assert np.array_equal(a.winner, b.winner) and np.array_equal(a.loser, b.loser)


def test_bad_config_raises():
    with pytest.raises(InputError):
        CrowdConfig(careless_rate=1.5)
    with pytest.raises(InputError):
        CrowdConfig(n_workers=0)
