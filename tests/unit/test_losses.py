"""Losses of the paper (Eqs. 2-9): gradchecks and known values on hand-made inputs."""
import math

import numpy as np
import pytest
import torch
from torch.autograd import gradcheck

from bigrasp import losses as L
from bigrasp.training.correspondence import build_correspondences, pack_correspondences

D = torch.float64


def _tiny(seed=0, n=12):
    g = torch.Generator().manual_seed(seed)
    points = torch.randn(1, n, 3, generator=g, dtype=D)
    labels = torch.tensor([[1, 1, 1, 2, 2, 2, 0, 0, 0, 0, 1, 2][:n]])
    s = torch.rand(1, n, generator=g, dtype=D)
    return points, labels, s


def test_correction_loss_known_value_and_gradcheck():
    s = torch.tensor([1.0, 0.0, 0.5, 0.2], dtype=D, requires_grad=True)
    labels = torch.tensor([1, 0, 2, 1])
    expected = (0.0 + 0.0 + 0.25 + 0.64) / 4
    assert L.correction_loss(s, labels).item() == pytest.approx(expected)
    assert gradcheck(lambda x: L.correction_loss(x, labels), (s,))


def test_correspondence_loss_nearest_member_and_gradcheck():
    points = torch.tensor([[[0.0, 0, 0], [1, 0, 0], [0, 2, 0], [5, 5, 5]]], dtype=D)
    labels = np.array([1, 2, 2, 0])
    packed = pack_correspondences([build_correspondences(labels)])
    gt = packed.vectors(points)
    v = torch.zeros(1, 4, 3, dtype=D)
    v[0, 0] = torch.tensor([1.0, 0.0, 0.0])      # exactly on partner 1: zero error
    v[0, 1] = torch.tensor([-1.0, 0.5, 0.0])     # GT for point 1 is (-1, 0, 0): error 0.25
    v[0, 2] = torch.tensor([0.0, -2.0, 1.0])     # GT for point 2 is (0, -2, 0): error 1
    got = L.correspondence_loss(v, gt, packed.valid, packed.batch_idx, packed.query_idx)
    assert got.item() == pytest.approx((0 + 0.25 + 1.0) / 4)
    v = (v + 0.1 * torch.randn_like(v)).requires_grad_()
    assert gradcheck(lambda x: L.correspondence_loss(x, gt, packed.valid, packed.batch_idx,
                                                     packed.query_idx), (v,))


def test_find_partners_uses_predicted_vector_and_opposite_hand():
    points = torch.tensor([[[0.0, 0, 0], [1, 0, 0], [3, 0, 0], [1.1, 0, 0]]])
    labels = torch.tensor([[1, 2, 2, 0]])
    v = torch.zeros(1, 4, 3)
    v[0, 0, 0] = 2.9                               # lands next to point 2, not 1
    partners = L.find_partners(points, v, labels)
    assert partners.tolist() == [[2, 0, 0, -1]]


def test_adjustment_loss_a1_known_value_and_gradcheck():
    b = torch.tensor([[0.9, 0.2, 0.5, 0.0]], dtype=D, requires_grad=True)
    partners = torch.tensor([[1, 0, -1, -1]])
    assert L.adjustment_loss_a1(b, partners).item() == pytest.approx(2 * 0.49 / 4)
    assert gradcheck(lambda x: L.adjustment_loss_a1(x, partners), (b,))


def test_adjustment_loss_a2_psi_modes():
    labels = torch.tensor([[0, 1, 2, 0]])
    s = torch.tensor([[0.1, 0.9, 0.2, 0.3]], dtype=D)
    assert L.adjustment_loss_a2(s.clone(), s, labels).item() == 0.0   # B = S
    b = s + 1.0
    assert L.adjustment_loss_a2(b, s, labels, "base").item() == pytest.approx(3 / 4)
    assert L.adjustment_loss_a2(b, s, labels, "iteration").item() == pytest.approx(2 / 4)
    assert L.adjustment_loss_a2(b, s, labels, "none").item() == pytest.approx(1.0)
    with pytest.raises(ValueError):
        L.psi_mask(labels, "bogus")
    bb = (s + 0.3).requires_grad_()
    for mode in L.PSI_MODES:
        assert gradcheck(lambda x: L.adjustment_loss_a2(x, s, labels, mode), (bb,))


def test_adjustment_loss_combines_with_lambdas():
    points, labels, s = _tiny()
    b = s + 0.2 * torch.randn_like(s)
    partners = L.find_partners(points, torch.zeros_like(points), labels)
    la = L.adjustment_loss(b, s, labels, partners)
    ref = L.adjustment_loss_a1(b, partners) + 1.5 * L.adjustment_loss_a2(b, s, labels)
    assert la.item() == pytest.approx(ref.item())
    no_a2 = L.adjustment_loss(b, s, labels, partners, use_la2=False)
    assert no_a2.item() == pytest.approx(L.adjustment_loss_a1(b, partners).item())


def test_physics_balance_loss_symmetric_pair_is_zero_and_offset_is_known():
    labels = torch.tensor([[1, 2, 0]])
    b = torch.tensor([[0.9, 0.9, 0.1]], dtype=D)
    sym = torch.tensor([[[0.7, 0.2, 0.5], [-0.7, -0.2, -0.1], [0, 0, 0]]], dtype=D)
    assert L.physics_balance_loss(sym, b, labels).item() == pytest.approx(0.0, abs=1e-5)
    off = sym.clone()
    off[0, 1] = torch.tensor([-0.1, 0.6, 0.3])     # midpoint (0.3, 0.4, 0.4): horizontal 0.5
    assert L.physics_balance_loss(off, b, labels).item() == pytest.approx(0.5)


def test_physics_balance_loss_picks_highest_b_and_gradcheck():
    pts = torch.tensor([[[1.0, 0, 0], [0.2, 0, 0], [-1.0, 0, 0], [0, 0, 1]]], dtype=D)
    labels = torch.tensor([[1, 1, 2, 0]])
    b = torch.tensor([[1.0, 0.0, 1.0, 0.5]], dtype=D)
    # with T = 0.05 the right hand is x = 1 up to a weight e^-20 on x = 0.2
    assert L.physics_balance_loss(pts, b, labels).item() == pytest.approx(0.0, abs=1e-5)
    b = torch.tensor([[0.4, 0.6, 0.7, 0.1]], dtype=D, requires_grad=True)
    assert gradcheck(lambda x: L.physics_balance_loss(pts, x, labels, temperature=0.3), (b,))


def test_total_and_classify_loss():
    lc, la, lp = (torch.tensor(x, dtype=D) for x in (0.5, 0.25, 0.125))
    assert L.total_loss(lc, la, lp).item() == pytest.approx(0.5 + 0.25 + 0.25)
    logits = torch.zeros(1, 4, 3, dtype=D, requires_grad=True)
    labels = torch.tensor([[0, 1, 2, 0]])
    got = L.classify_loss(logits, labels, torch.tensor(1.0, dtype=D))
    assert got.item() == pytest.approx(1.5 * math.log(3) + 1.0)
    w = torch.tensor([1.0, 2.0, 2.0], dtype=D)
    assert gradcheck(lambda x: L.classify_loss(x, labels, lc, class_weights=w),
                     (torch.randn(1, 4, 3, dtype=D, requires_grad=True),))


def test_gt_correspondences_sampling_and_right_only():
    labels = np.array([1] * 5 + [2] * 30 + [0] * 10)
    cs = build_correspondences(labels, max_per_point=8, seed=1)
    assert cs.query_idx.size == 35 and cs.partner_idx.shape == (35, 8)
    right_rows = cs.partner_idx[:5]
    assert np.all(labels[right_rows] == 2)
    assert all(len(set(r)) == 8 for r in right_rows)               # sampled without repeats
    left_rows = cs.partner_idx[5:]
    assert np.all(left_rows[:, :5] >= 0) and np.all(left_rows[:, 5:] == -1)  # 5 right partners
    ro = build_correspondences(labels, right_only=True)
    assert set(labels[ro.query_idx]) == {1}
    empty = build_correspondences(np.array([1, 1, 0]))
    assert empty.query_idx.size == 0


def test_adjustment_loss_a1_lift_moves_only_the_lower_member_upwards():
    b = torch.tensor([[0.9, 0.2, 0.5, 0.0]], dtype=D, requires_grad=True)
    partners = torch.tensor([[1, 0, -1, -1]])
    loss = L.adjustment_loss_a1(b, partners, mode="lift")
    assert loss.item() == pytest.approx(0.49 / 4)            # only the pair member at 0.2 counts
    loss.backward()
    assert b.grad[0, 0].item() == 0.0 and b.grad[0, 1].item() < 0.0   # descent raises b_1
    with pytest.raises(ValueError, match="L_a1 mode"):
        L.adjustment_loss_a1(b, partners, mode="sideways")


def test_adjustment_loss_a1_partnered_norm_weighs_each_object_by_its_own_pairs():
    # object 0: one pair among 4 points (gap 0.7); object 1: no pair at all (skipped, not a zero)
    b = torch.tensor([[0.9, 0.2, 0.5, 0.0], [0.1, 0.1, 0.1, 0.1]], dtype=D, requires_grad=True)
    partners = torch.tensor([[1, 0, -1, -1], [-1, -1, -1, -1]])
    # 1/N over all 8 points: 2 * 0.49 / 8; per partnered point of object 0 only: 2 * 0.49 / 2
    assert L.adjustment_loss_a1(b, partners).item() == pytest.approx(2 * 0.49 / 8)
    part = L.adjustment_loss_a1(b, partners, norm="partnered")
    assert part.item() == pytest.approx(0.49)
    assert gradcheck(lambda x: L.adjustment_loss_a1(x, partners, norm="partnered"), (b,))
    # a small region pulls as hard as a large one: same gap, 1 pair among 4 vs 2 pairs among 4
    small = L.adjustment_loss_a1(b[:1], partners[:1], mode="lift", norm="partnered")
    b2 = torch.tensor([[0.9, 0.2, 0.9, 0.2]], dtype=D)
    large = L.adjustment_loss_a1(b2, torch.tensor([[1, 0, 3, 2]]), mode="lift", norm="partnered")
    assert small.item() == pytest.approx(large.item())
    with pytest.raises(ValueError, match="L_a1 norm"):
        L.adjustment_loss_a1(b, partners, norm="sum")
