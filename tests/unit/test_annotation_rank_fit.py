import numpy as np
import pytest
from scipy.stats import spearmanr

from bigrasp.annotation.crowd import Comparisons, CrowdConfig
from bigrasp.annotation.rank_fit import (
    RankFitConfig, fit_bradley_terry, knn_laplacian, scores_to_saliency, single_hand_saliency,
)
from bigrasp.annotation.toy_objects import toy_object
from bigrasp.errors import InputError


@pytest.fixture(scope="module")
def mug():
    return toy_object("mug", 1500, np.random.default_rng(7))


def _fit(obj, cpw, seed=0):
    cfg = CrowdConfig(comparisons_per_worker=cpw, seed=seed)
    return single_hand_saliency(obj.points, obj.normals, obj.part_ids, obj.category, cfg,
                                np.random.default_rng(seed), center=obj.center)


def test_laplacian_is_symmetric_with_zero_row_sums():
    pts = np.random.default_rng(0).random((200, 3))
    lap = knn_laplacian(pts, 6)
    assert abs(lap - lap.T).max() == 0
    assert np.allclose(np.asarray(lap.sum(axis=1)).ravel(), 0)
    assert lap.diagonal().min() >= 6


def test_bradley_terry_recovers_a_chain_order():
    # points on a line, every neighbour pair compared in favour of the higher index
    n = 50
    pts = np.stack([np.arange(n, dtype=float), np.zeros(n), np.zeros(n)], 1)
    win = np.arange(1, n)
    comp = Comparisons(winner=win, loser=win - 1, worker=np.zeros(n - 1, dtype=np.int64))
    x = fit_bradley_terry(comp, knn_laplacian(pts, 2), RankFitConfig(lam_smooth=0.1))
    assert np.all(np.diff(x) > 0)


def test_generous_budget_recovers_latent_order(mug):
    res = _fit(mug, 400)
    assert res.n_comparisons == 30 * 400
    assert res.spearman >= 0.8
    assert np.isclose(res.spearman, spearmanr(res.s, res.latent).statistic)


def test_tiny_budget_degrades_but_stays_valid(mug):
    generous, tiny = _fit(mug, 400), _fit(mug, 3)
    assert tiny.n_comparisons == 90
    assert 0.2 < tiny.spearman < generous.spearman
    assert np.all(np.isfinite(tiny.s)) and tiny.s.min() >= 0 and tiny.s.max() <= 1


def test_saliency_is_high_on_the_handle(mug):
    res = _fit(mug, 200)
    handle = mug.part_ids == 1
    assert res.s[handle].mean() > res.s[~handle].mean() + 0.2


def test_robust_minmax_mapping():
    x = np.linspace(-3.0, 5.0, 1001)
    s = scores_to_saliency(x, RankFitConfig(low_percentile=10, high_percentile=90))
    assert s.dtype == np.float32 and s.min() == 0 and s.max() == 1
    assert np.isclose(s[500], 0.5, atol=1e-3) and np.mean(s == 1.0) == pytest.approx(0.1, abs=0.01)
    assert np.all(scores_to_saliency(np.zeros(10), RankFitConfig()) == 0.5)


def test_same_seed_same_saliency(mug):
    a, b = _fit(mug, 50, seed=3), _fit(mug, 50, seed=3)
    assert np.array_equal(a.s, b.s)
    assert not np.array_equal(a.s, _fit(mug, 50, seed=4).s)


def test_bad_points_raise(mug):
    with pytest.raises(InputError):
        single_hand_saliency(mug.points[:, :2], mug.normals, mug.part_ids, "mug", CrowdConfig())
