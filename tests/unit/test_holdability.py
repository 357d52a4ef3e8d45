"""The holdability bound of a trial's targets (``bigrasp.grasp.holdability``), with known answers."""
import math

import numpy as np
import pytest

from bigrasp.grasp.holdability import holdability_metrics, holdable, target_hold_force


def _cube_samples(h: float = 0.05, n: int = 11):
    """Samples and outward normals of the faces of a cube of half-size ``h`` centred at the origin."""
    g = np.linspace(-h, h, n)
    a, b = np.meshgrid(g, g)
    a, b = a.ravel(), b.ravel()
    pts, nrm = [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            p = np.zeros((len(a), 3))
            p[:, axis] = sign * h
            others = [k for k in range(3) if k != axis]
            p[:, others[0]], p[:, others[1]] = a, b
            n_ = np.zeros_like(p)
            n_[:, axis] = sign
            pts.append(p), nrm.append(n_)
    return np.concatenate(pts), np.concatenate(nrm)


def test_two_opposite_side_contacts_hold_with_the_force_friction_asks():
    pts, nrm = _cube_samples()
    sides = [np.array([[-0.05, 0.0, 0.0]]), np.array([[0.05, 0.0, 0.0]])]
    f = target_hold_force(sides, pts, nrm, np.zeros(3), 0.1, mu=0.5, tilt_deg=0.0)
    # friction carries the weight: 2 mu N >= m g, so N = m g / (2 mu) = 0.981 N (the 8-edge cone
    # inscribed in the circular one asks a little more)
    assert 0.981 <= f <= 0.981 / math.cos(math.pi / 8) + 1e-6
    assert holdable(f, 8.0)
    # tilting the weight 15 degrees only asks more, and a 2 kg object asks 20 times as much: not holdable
    assert target_hold_force(sides, pts, nrm, np.zeros(3), 0.1, mu=0.5) > f
    heavy = target_hold_force(sides, pts, nrm, np.zeros(3), 2.0, mu=0.5, tilt_deg=0.0)
    assert heavy == pytest.approx(20 * f, rel=1e-6) and not holdable(heavy, 8.0)


def test_contacts_that_can_only_push_down_never_hold():
    pts, nrm = _cube_samples()
    top = pts[(nrm[:, 2] > 0.5) & (np.abs(pts[:, :2]).max(1) < 0.049)]   # the top face, edges apart
    assert target_hold_force([top], pts, nrm, np.zeros(3), 0.1) == math.inf
    assert not holdable(math.inf, 8.0)
    assert target_hold_force([np.zeros((0, 3))], pts, nrm, np.zeros(3), 0.1) == math.inf


def test_a_patch_far_from_the_centre_of_mass_asks_more_than_the_same_patch_near_it():
    pts, nrm = _cube_samples()
    near = pts[(np.abs(pts[:, 0]) > 0.049) & (np.abs(pts[:, 1]) < 0.011) & (np.abs(pts[:, 2]) < 0.011)]
    assert len(near) == 18           # nine samples on each of the two opposite faces
    f_near = target_hold_force([near], pts, nrm, np.zeros(3), 0.3)
    f_far = target_hold_force([near], pts, nrm, np.array([0.0, 0.2, 0.0]), 0.3)   # the object's mass 20 cm away
    assert math.isfinite(f_near) and f_far > 3 * f_near


def test_metrics_count_holdable_targets_and_the_lift_rate_among_them():
    rows = [{"method": "ours", "target_holdable": True, "success": True},
            {"method": "ours", "target_holdable": True, "success": False},
            {"method": "single", "target_holdable": False, "success": True},
            {"method": "single", "target_holdable": True, "success": True},
            {"method": "single", "target_holdable": None, "success": False}]
    m = holdability_metrics(rows)
    assert m["sim/holdable_rate_ours"] == 1.0 and m["sim/success_rate_holdable_ours"] == 0.5
    assert m["sim/holdable_rate_single"] == 0.5 and m["sim/success_rate_holdable_single"] == 1.0
