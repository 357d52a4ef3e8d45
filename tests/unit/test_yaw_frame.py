"""The canonical yaw frame (bigrasp.nets.yaw): known angles, and networks that become invariant to
a turn of the object about the vertical."""
import math

import pytest
import torch

from bigrasp.nets.bcpn import BCPN
from bigrasp.nets.bspn import BSPN
from bigrasp.nets.correction import CorrectionModule
from bigrasp.nets.yaw import canonical_points, from_canonical, to_canonical, yaw_cos_sin

SMALL = dict(enc_widths=(8, 16, 16, 16, 32), dec_widths=(16, 16, 8))


def _turn(points: torch.Tensor, angle: float) -> torch.Tensor:
    c, s = math.cos(angle), math.sin(angle)
    r = torch.tensor([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return points @ r.T


def _cloud(seed=0, n=96):
    g = torch.Generator().manual_seed(seed)
    p = torch.randn(1, n, 3, generator=g)
    w = torch.zeros(1, n)
    w[0, :10] = 1.0
    p[0, :10] += torch.tensor([0.0, 2.0, 0.5])      # a salient "handle" on +y
    return p, w


def test_weighted_centroid_on_plus_y_gives_ninety_degrees():
    p = torch.tensor([[[0.0, 1.0, 0.3], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]]])
    w = torch.tensor([[1.0, 0.0, 0.0]])
    assert torch.allclose(yaw_cos_sin(p, w), torch.tensor([[0.0, 1.0]]), atol=1e-6)
    q, cs = canonical_points(p, w)
    assert torch.allclose(q[0, 0], torch.tensor([1.0, 0.0, 0.3]), atol=1e-6)   # turned onto +x
    assert torch.allclose(q[..., 2], p[..., 2])                                 # z untouched


def test_symmetric_map_keeps_identity_and_inverse_round_trips():
    p = torch.tensor([[[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]]])
    assert torch.allclose(yaw_cos_sin(p, torch.ones(1, 2)), torch.tensor([[1.0, 0.0]]))
    v = torch.randn(2, 5, 3)
    cs = torch.nn.functional.normalize(torch.randn(2, 2), dim=1)
    assert torch.allclose(from_canonical(to_canonical(v, cs), cs), v, atol=1e-6)
    assert canonical_points(v, torch.ones(2, 5), enabled=False) == (v, None)


@pytest.mark.parametrize("angle", [0.7, -2.1, math.pi])
def test_networks_with_the_frame_ignore_a_turn_about_z(angle):
    p, w = _cloud()
    q = _turn(p, angle)
    torch.manual_seed(0)
    cm = CorrectionModule((8, 16, 16, 16, 32), (16, 16, 8), canonical_yaw=True).eval()
    torch.nn.init.normal_([m for m in cm.decoder.modules() if isinstance(m, torch.nn.Linear)][-1].weight)
    bspn = BSPN(canonical_yaw=True, **SMALL).eval()
    bcpn = BCPN(canonical_yaw=True, **SMALL).eval()
    with torch.no_grad():
        assert torch.allclose(cm(p, w), cm(q, w), atol=1e-5)
        assert torch.allclose(bspn.predict_delta(p, w), bspn.predict_delta(q, w), atol=1e-5)
        assert torch.allclose(bcpn.predict_logits(p, w), bcpn.predict_logits(q, w), atol=1e-5)
        b = torch.rand(1, p.shape[1], generator=torch.Generator().manual_seed(3))
        assert torch.allclose(bcpn.predict_logits(p, b, w), bcpn.predict_logits(q, b, w), atol=1e-5)
        # vectors turn with the object: V(turned) = turn(V)
        assert torch.allclose(bspn.predict_vectors(q, w), _turn(bspn.predict_vectors(p, w), angle), atol=1e-5)
        plain = BSPN(canonical_yaw=False, **SMALL).eval()
        assert not torch.allclose(plain.predict_delta(p, w), plain.predict_delta(q, w), atol=1e-3)
