"""Q1 (generalised Ferrari–Canny) against analytic values and a brute-force facet enumeration."""
from itertools import combinations

import numpy as np
import pytest

from bigrasp.errors import InputError
from bigrasp.grasp.quality import (Q1Config, contact_wrenches, planar_contact_wrenches, q1,
                                   q1_from_wrenches, q1_with_config)

MU = 0.5
ORIGIN = np.zeros(3)


def brute_force_q1(w: np.ndarray, tol: float = 1e-9) -> float:
    """Independent reference: enumerate every d-subset of wrenches, keep the hyperplanes through
    d affinely independent points that support the whole set (facets), and take the smallest
    signed distance of the origin to them (0 if the origin is not strictly inside)."""
    m, d = w.shape
    idx = np.array(list(combinations(range(m), d)))          # (S, d)
    base = w[idx[:, 0]]                                      # (S, d)
    diffs = w[idx[:, 1:]] - base[:, None, :]                 # (S, d-1, d)
    _, s, vt = np.linalg.svd(diffs, full_matrices=True)
    ok = s[:, -1] > 1e-9                                     # affinely independent subsets
    nrm, base = vt[ok, -1, :], base[ok]                      # (S', d) unit normals
    b = (nrm * base).sum(1)                                  # (S',)
    side = w @ nrm.T - b                                     # (m, S')
    pos, neg = (side > tol).any(0), (side < -tol).any(0)
    support = ~(pos & neg)                                   # all wrenches on one side
    if not support.any():
        return 0.0
    # orient outward: all points on the non-positive side
    sign = np.where(pos[support], -1.0, 1.0)
    dist = sign * b[support]
    return float(dist.min()) if dist.min() > tol else 0.0


def sphere_contacts(dirs):
    p = np.asarray(dirs, dtype=float)
    p = p / np.linalg.norm(p, axis=1, keepdims=True)
    return p, -p


def test_antipodal_pair_6d_is_zero_because_torsion_is_unresisted():
    """Two point contacts at ±x on the unit sphere: every wrench has zero torque about x
    (p x f with p on the x axis has no x component), so the hull is flat in 6D and Q1 = 0."""
    p, n = sphere_contacts([[1, 0, 0], [-1, 0, 0]])
    assert q1(p, n, ORIGIN, mu=MU) == 0.0


def test_planar_antipodal_pair_matches_analytic_value():
    """Unit disk, contacts (±1, 0), inward normals, edges n ± mu t, rho = 1. The four wrenches
    (-1, ±mu, ±mu), (1, ±mu, ∓mu) are alternate corners of the box [-1,1]x[-mu,mu]^2, a
    tetrahedron whose faces -x + y/mu + z/mu = -1 (and its symmetric images) lie at distance
    1 / sqrt(1 + 2/mu^2) = mu / sqrt(mu^2 + 2) = 1/3 for mu = 0.5."""
    w = planar_contact_wrenches([[1, 0], [-1, 0]], [[-1, 0], [1, 0]], [0, 0], mu=MU)
    assert q1_from_wrenches(w) == pytest.approx(MU / np.sqrt(MU ** 2 + 2), abs=1e-9)
    assert q1_from_wrenches(w) == pytest.approx(1 / 3, abs=1e-9)


def test_planar_three_contacts_120_degrees_matches_analytic_value():
    """Unit disk, contacts at 0°, 120°, 240°. Each contact gives (-p + mu t, +mu) and
    (-p - mu t, -mu): two triangles at tau = ±mu rotated by ±atan(mu) — an antiprism.
    Top/bottom faces are at distance mu; a side face through v1+ = (1,-mu,mu), v1- = (1,mu,-mu)
    and v2+ = R120 (1,-mu) has normal (-b, a, a) with a = -3/2 + sqrt(3)/2 mu,
    b = sqrt(3)/2 + 3/2 mu, distance b / sqrt(b^2 + 2 a^2) (0.731 for mu = 0.5).
    So Q1 = min(mu, b / sqrt(b^2 + 2a^2)) = 0.5."""
    ang = np.deg2rad([0, 120, 240])
    p = np.stack([np.cos(ang), np.sin(ang)], 1)
    w = planar_contact_wrenches(p, -p, [0, 0], mu=MU)
    a, b = -1.5 + np.sqrt(3) / 2 * MU, np.sqrt(3) / 2 + 1.5 * MU
    expected = min(MU, b / np.sqrt(b * b + 2 * a * a))
    assert expected == pytest.approx(0.5)
    assert q1_from_wrenches(w) == pytest.approx(expected, abs=1e-9)
    assert brute_force_q1(w) == pytest.approx(expected, abs=1e-9)


def test_three_contacts_120_degrees_on_sphere_6d():
    """Three equatorial contacts at 120°: force closure in 6D (torsion about z is taken by the
    tangential friction), so Q1 > 0; it is bounded by the support in the +f_z direction (= mu,
    the z-edges of the cones) and equals the brute-force facet enumeration."""
    ang = np.deg2rad([0, 120, 240])
    p, n = sphere_contacts(np.stack([np.cos(ang), np.sin(ang), 0 * ang], 1))
    for edges in (4, 8):
        val = q1(p, n, ORIGIN, mu=MU, n_edges=edges)
        w = contact_wrenches(p, n, ORIGIN, mu=MU, n_edges=edges)
        assert 0.0 < val <= MU + 1e-12
        assert val == pytest.approx(brute_force_q1(w), abs=1e-9)
    # contact order and a common translation of points and centre do not matter
    shift = np.array([0.3, -2.0, 5.0])
    assert q1(p[::-1] + shift, n[::-1], shift, mu=MU) == pytest.approx(q1(p, n, ORIGIN, mu=MU))


@pytest.mark.parametrize("edges, expected", [(4, MU / np.sqrt(3)), (8, MU * np.sqrt(2 / 3))])
def test_six_contacts_on_axes_match_analytic_value(edges, expected):
    """Contacts at ±e_x, ±e_y, ±e_z on the unit sphere (rho = 1). As p x n = 0 every torque is
    mu (p x s) for a cone edge direction s ⊥ p. Forces are strong (support 1 along each axis),
    torsion is the weak direction: for u = (0, d) the support is mu * max_a |component of d
    reachable at the contact on axis a|. With 4 axis-aligned edges the torques are ±mu e_k, so
    h = mu ||d||_inf, minimised at d = (1,1,1)/sqrt(3): Q1 = mu/sqrt(3) (0.2887); the 12 wrenches
    with torque +mu e_k span that facet (force differences 3D + torque differences 2D = 5D).
    With 8 edges the diagonal edges reach any torque of size mu orthogonal to e_a, so
    h = mu max_a sqrt(1 - d_a^2), minimised at the same d: Q1 = mu sqrt(2/3) (0.4082)."""
    p, n = sphere_contacts(np.concatenate([np.eye(3), -np.eye(3)]))
    assert q1(p, n, ORIGIN, mu=MU, n_edges=edges) == pytest.approx(expected, abs=1e-9)


def test_contacts_on_one_side_give_zero():
    p, n = sphere_contacts([[1, 0, 0], [0.9, 0.3, 0.0], [0.9, -0.3, 0.1], [0.8, 0.0, -0.4]])
    assert q1(p, n, ORIGIN, mu=MU) == 0.0
    assert brute_force_q1(contact_wrenches(p, n, ORIGIN, mu=MU, n_edges=4)) == 0.0


def test_matches_brute_force_on_random_grasps():
    rng = np.random.default_rng(0)
    nonzero = 0
    for _ in range(6):
        p, n = sphere_contacts(rng.normal(size=(3, 3)))
        w = contact_wrenches(p, n, ORIGIN, mu=0.7, n_edges=4)     # 12 wrenches: 924 subsets
        val = q1_from_wrenches(w)
        assert val == pytest.approx(brute_force_q1(w), abs=1e-8)
        nonzero += val > 0
    assert nonzero >= 1


def test_torque_scale_and_config():
    p, n = sphere_contacts(np.concatenate([np.eye(3), -np.eye(3)]))
    # doubling the object (points at radius 2) with rho = 2 gives the same wrench set
    assert q1(2 * p, n, ORIGIN, mu=MU, n_edges=4) == pytest.approx(MU / np.sqrt(3))
    assert q1(2 * p, n, ORIGIN, mu=MU, n_edges=4, torque_scale=4.0) == pytest.approx(MU / np.sqrt(3) / 2)
    cfg = Q1Config(mu=MU, n_edges=8)
    assert q1_with_config(p, n, ORIGIN, cfg) == pytest.approx(MU * np.sqrt(2 / 3))


def test_bad_input_raises():
    with pytest.raises(InputError):
        q1(np.zeros((3, 3)), np.ones((2, 3)), ORIGIN)
    with pytest.raises(InputError):
        q1(np.ones((2, 3)), np.zeros((2, 3)), ORIGIN)
    assert q1(np.zeros((0, 3)), np.zeros((0, 3)), ORIGIN) == 0.0
