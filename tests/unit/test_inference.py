"""predict_object: when the B >= τ mask leaves no right-hand point, refinement chooses its pair
on BCPN's unmasked labels, and the prediction says so."""
import numpy as np
import torch
from torch import nn

from bigrasp.inference import _salient_pair_labels, predict_object

from .test_model_set import _set


class _SideBCPN(nn.Module):
    """Stands in for BCPN: right hand where x > 0, left hand elsewhere (class 0 never wins)."""

    def predict_logits(self, p, b, yaw=None):
        right = (p[..., 0] > 0).float()
        return torch.stack([torch.full_like(right, -5.0), right, 1 - right], dim=-1)


def _case(tau):
    ms = _set(0)
    ms.bcpn, ms.config.bcpn_tau = _SideBCPN(), tau
    v = np.random.default_rng(0).normal(size=(400, 3))
    p = (v / np.linalg.norm(v, axis=1, keepdims=True)).astype(np.float32)
    return ms, p, predict_object(ms, p, p.copy(), scale=0.1)


def test_a_mask_that_removes_every_right_point_falls_back_to_the_unmasked_labels():
    _, p, pred = _case(tau=2.0)                   # B is clipped to [0, 1]: the mask removes every label
    assert (pred.labels == 0).all()
    assert pred.refine is not None
    assert any("without the B >= tau mask" in f for f in pred.fallbacks)
    r, other = pred.refine.pair_after
    assert p[r, 0] > 0 and p[other, 0] <= 0       # the pair follows BCPN's own sides


def test_no_fallback_when_the_mask_keeps_both_sides():
    _, p, pred = _case(tau=0.0)
    assert ((pred.labels == 1) == (p[:, 0] > 0)).all()
    assert pred.refine is not None
    assert not any("tau mask" in f for f in pred.fallbacks)


class _OneSideBCPN(nn.Module):
    """Stands in for a BCPN that labels every point left-handed."""

    def predict_logits(self, p, b, yaw=None):
        zero = torch.zeros_like(p[..., 0])
        return torch.stack([zero - 5.0, zero - 5.0, zero + 5.0], dim=-1)


def test_one_sided_labels_refine_on_the_two_most_salient_regions():
    ms = _set(0)
    ms.bcpn, ms.config.bcpn_tau = _OneSideBCPN(), 0.0
    v = np.random.default_rng(0).normal(size=(400, 3))
    p = (v / np.linalg.norm(v, axis=1, keepdims=True)).astype(np.float32)
    pred = predict_object(ms, p, p.copy(), scale=0.1)
    assert (pred.labels == 2).all()
    assert pred.refine is not None and np.isfinite(pred.refine.balance_after)
    assert any("two most salient regions" in f for f in pred.fallbacks)
    r, other = pred.refine.pair_after
    sides = _salient_pair_labels(p, pred.b)            # the more salient half is the right hand
    assert sides[r] == 1 and sides[other] != 1
    assert set(np.unique(sides)) == {0, 1, 2}
