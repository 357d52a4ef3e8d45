import numpy as np
import pytest
import torch

from bigrasp.errors import InputError
from bigrasp.nets.refine import RefineMLP, refine_features
from bigrasp.physics import balance_distance
from bigrasp.refinement import (RefineConfig, expected_pair_balance, hard_balance, refine_saliency,
                                soft_balance)


def _sphere(n=1500, seed=0):
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(n, 3))
    return (v / np.linalg.norm(v, axis=1, keepdims=True)).astype(np.float32)


def _angle_to(p, d):
    d = np.asarray(d, float) / np.linalg.norm(d)
    return np.arccos(np.clip(p @ d, -1, 1))


def _mug_like_case(p, radius=0.3):
    """Right patch at +x; an unbalanced left candidate beside it (+x, rotated 0.8 rad about z) with
    high B; a balanced left candidate at -x with lower B; everything else low."""
    ar, au, ab = _angle_to(p, [1, 0, 0]), _angle_to(p, [np.cos(0.8), np.sin(0.8), 0]), _angle_to(p, [-1, 0, 0])
    labels, b = np.zeros(len(p), int), np.full(len(p), 0.1)
    for mask_ang, lab, peak in ((ar, 1, 0.9), (au, 2, 0.85), (ab, 2, 0.6)):
        m = mask_ang < radius
        labels[m], b[m] = lab, peak - 0.3 * mask_ang[m]  # peaked at the patch centre
    return b.astype(np.float32), labels, ab < radius


def test_refinement_moves_the_pair_to_the_balanced_candidate():
    p = _sphere()
    b, labels, balanced = _mug_like_case(p)
    res = refine_saliency(p, b, labels, RefineConfig(seed=0))
    assert res.balance_before > 0.8                       # B prefers the +x candidate
    assert res.reached and res.balance_after < 0.12
    assert 0 < res.iterations <= 300
    r, other = res.pair_after
    assert labels[r] == 1 and balanced[other]              # max non-right point now at -x
    assert res.history[0] == pytest.approx(res.balance_before) and res.history[-1] == res.balance_after
    # the regulariser keeps the map close to B away from the pair
    assert np.abs(res.b_refined - b).mean() < 0.15


def test_balanced_input_needs_no_iteration_and_is_unchanged():
    p = _sphere()
    b, labels, _ = _mug_like_case(p)
    b = b.copy()
    b[labels == 2] = np.where(p[labels == 2, 0] < 0, b[labels == 2] + 0.3, b[labels == 2])
    res = refine_saliency(p, b, labels)
    assert res.reached and res.iterations == 0
    assert np.array_equal(res.b_refined, b)                # R starts at exactly zero


def test_unbalanceable_object_reports_not_reached_at_the_cap():
    p = _sphere()
    b, labels, _ = _mug_like_case(p)
    q = p.copy()
    q[:, 0] = np.abs(q[:, 0]) + 0.5                        # every midpoint is >= 0.5 off the axis
    res = refine_saliency(q, b, labels, RefineConfig(max_iters=25, patience=0))
    assert not res.reached and res.iterations == 25 and res.balance_after >= 0.5
    assert len(res.history) == 26


def test_a_stalled_refinement_stops_after_patience_steps():
    """Every midpoint stays >= 0.5 off the axis: the best hard balance stops improving, and the
    loop ends `patience` steps after its last improvement instead of at the cap."""
    p = _sphere()
    b, labels, _ = _mug_like_case(p)
    q = p.copy()
    q[:, 0] = np.abs(q[:, 0]) + 0.5
    res = refine_saliency(q, b, labels, RefineConfig(max_iters=1000, patience=20))
    assert not res.reached and res.iterations < 1000
    h = res.history
    best_at = int(np.argmin(h))
    assert len(h) - 1 - best_at == 20                      # stopped exactly 20 steps after the best
    # the default patience never cuts a run that still improves: the balanced case still converges
    b2, labels2, _ = _mug_like_case(p)
    assert refine_saliency(p, b2, labels2, RefineConfig(patience=5)).reached


def test_refinement_is_deterministic_with_a_seed():
    p = _sphere(800, seed=2)
    b, labels, _ = _mug_like_case(p)
    a = refine_saliency(p, b, labels, RefineConfig(seed=3))
    c = refine_saliency(p, b, labels, RefineConfig(seed=3))
    assert a.iterations == c.iterations and np.array_equal(a.b_refined, c.b_refined)


def test_soft_balance_tends_to_hard_balance_and_has_gradients():
    p = torch.from_numpy(_sphere(300))
    b_np, labels, _ = _mug_like_case(p.numpy())
    b, is_right = torch.from_numpy(b_np), torch.from_numpy(labels == 1)
    assert float(soft_balance(p, b, is_right, 1e-4)) == pytest.approx(hard_balance(p, b, is_right), abs=1e-4)
    bb = b.double().requires_grad_(True)
    assert torch.autograd.gradcheck(lambda x: soft_balance(p.double(), x, is_right, 0.05), (bb,))


def test_refine_mlp_shapes_and_zero_start():
    p, b, lab = torch.zeros(10, 3), torch.rand(10), torch.tensor([0, 1, 2] * 3 + [1])
    feats = refine_features(p, b, lab)
    assert feats.shape == (10, 7) and torch.equal(feats[:, 4:].sum(1), torch.ones(10))
    assert torch.equal(RefineMLP()(feats), torch.zeros(10))


def test_bad_labels_raise():
    p = _sphere(50)
    with pytest.raises(InputError):
        refine_saliency(p, np.ones(50), np.zeros(50, int))   # no right point
    with pytest.raises(InputError):
        refine_saliency(p, np.ones(49), np.ones(50, int))


def test_balance_matches_physics_module():
    p = torch.from_numpy(_sphere(100))
    b = torch.rand(100)
    is_right = torch.arange(100) < 50
    r, o = int(torch.where(is_right, b, -1.0).argmax()), int(torch.where(~is_right, b, -1.0).argmax())
    assert hard_balance(p, b, is_right) == pytest.approx(float(balance_distance(p[o], p[r])))


def test_expected_pair_balance_tends_to_hard_balance_and_has_gradients():
    p = torch.from_numpy(_sphere(300))
    b_np, labels, _ = _mug_like_case(p.numpy())
    b, is_right = torch.from_numpy(b_np), torch.from_numpy(labels == 1)
    assert float(expected_pair_balance(p, b, is_right, 1e-4)) == pytest.approx(
        hard_balance(p, b, is_right), abs=1e-4)
    # distinct values, so a finite-difference step never reorders the top-k boundary
    bb = torch.from_numpy(np.random.default_rng(0).uniform(size=300)).requires_grad_(True)
    assert torch.autograd.gradcheck(
        lambda x: expected_pair_balance(p.double(), x, is_right, 0.05, candidates=16), (bb,))


def test_expected_pair_balance_is_the_mean_over_pairs_not_the_balance_of_the_mean():
    """Two right points at ±y, two others at ±y, all equally salient: the mean pair sits on the
    axis (soft_pair 0), but a drawn pair is balanced only half the time."""
    p = torch.tensor([[0, 1, 0], [0, -1, 0], [0, 1, 0.5], [0, -1, 0.5]], dtype=torch.float32)
    b, is_right = torch.ones(4), torch.tensor([True, True, False, False])
    assert float(soft_balance(p, b, is_right, 0.02)) == pytest.approx(0, abs=1e-5)
    # pairs (±1, ±1): midpoints at y = 1, 0, 0, -1 → mean distance 0.5
    assert float(expected_pair_balance(p, b, is_right, 0.02)) == pytest.approx(0.5, abs=1e-5)


@pytest.mark.parametrize("objective", ["expected_pair", "soft_pair"])
def test_the_returned_map_is_the_best_one_seen(objective):
    p = _sphere()
    b, labels, _ = _mug_like_case(p)
    q = p.copy()
    q[:, 0] = np.abs(q[:, 0]) + 0.5
    res = refine_saliency(q, b, labels, RefineConfig(max_iters=40, patience=0, lr=0.05, objective=objective))
    assert res.balance_after == min(res.history) <= res.balance_before
    is_right = torch.from_numpy(labels == 1)
    assert hard_balance(torch.from_numpy(q), torch.from_numpy(res.b_refined), is_right) == pytest.approx(
        res.balance_after)


def test_unknown_objective_is_a_clear_error():
    p = _sphere(50)
    b, labels, _ = _mug_like_case(p)
    with pytest.raises(InputError, match="objective"):
        refine_saliency(p, b, labels, RefineConfig(objective="max"))


def test_a_pinned_right_point_stays_while_the_other_moves_to_balance_it():
    p = _sphere()
    b, labels, balanced = _mug_like_case(p)
    right = np.flatnonzero(labels == 1)
    pin = int(right[np.argsort(b[right])[len(right) // 2]])   # not the most salient right point
    res = refine_saliency(p, b, labels, RefineConfig(seed=0), right_anchor=pin)
    r, other = res.pair_after
    assert r == pin and res.pair_before[0] == pin
    assert res.reached and balanced[other]
    assert res.balance_after == pytest.approx(float(balance_distance(p[other], p[pin])), abs=1e-6)


def test_pinning_a_point_not_labelled_right_is_an_input_error():
    p = _sphere()
    b, labels, _ = _mug_like_case(p)
    with pytest.raises(InputError, match="pinned right point"):
        refine_saliency(p, b, labels, right_anchor=int(np.flatnonzero(labels != 1)[0]))
