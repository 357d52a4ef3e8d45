"""The grip that gravity asks of a contact set (``bigrasp.grasp.wrench_lp``), against answers by hand."""
import numpy as np
import pytest

from bigrasp.grasp.wrench_lp import required_grip, unbalanced_weight


def test_two_pads_squeezing_need_half_the_weight_over_mu_each():
    """Two opposite pads at friction mu carry the weight by friction alone: N = 1 / (2 mu) weights each."""
    p, n = np.array([[0.05, 0, 0], [-0.05, 0, 0]]), np.array([[-1.0, 0, 0], [1.0, 0, 0]])
    for mu in (0.5, 1.0):
        assert required_grip(p, n, [0, 0, 0], mu=mu, tilt_deg=0) == pytest.approx(1 / (2 * mu), rel=1e-6)
    # a tilted weight asks more of the same pads
    assert required_grip(p, n, [0, 0, 0], mu=0.5, tilt_deg=15) > 1.0


def test_support_from_below_carries_the_weight_and_one_side_cannot():
    assert required_grip([[0, 0, -0.05]], [[0, 0, 1.0]], [0, 0, 0], tilt_deg=0) == pytest.approx(1.0)
    assert required_grip([[0.05, 0, 0]], [[-1.0, 0, 0]], [0, 0, 0]) == np.inf      # one pad pushes it away
    assert required_grip(np.zeros((0, 3)), np.zeros((0, 3)), [0, 0, 0]) == np.inf


def test_contacts_far_from_the_centre_of_mass_need_more():
    """Pads squeezing 10 cm beside the centre of mass must also resist the weight's torque."""
    n = np.array([[-1.0, 0, 0], [1.0, 0, 0]])
    centred = required_grip([[0.05, 0, 0], [-0.05, 0, 0]], n, [0, 0, 0], tilt_deg=0)
    offset = required_grip([[0.05, 0.1, 0], [-0.05, 0.1, 0]], n, [0, 0, 0], tilt_deg=0)
    assert offset > centred


def test_the_unbalanced_weight_is_zero_where_the_grip_fits_the_bound_and_grows_as_it_does_not():
    """Two centred pads at mu 0.5 need 1 weight each for the vertical weight: within a bound of 5
    nothing is left; with 0.5 each they lift half the weight (2 x 0.5 x 0.5), with 0.25 a quarter."""
    p, n = np.array([[0.05, 0, 0], [-0.05, 0, 0]]), np.array([[-1.0, 0, 0], [1.0, 0, 0]])
    assert unbalanced_weight(p, n, [0, 0, 0], tilt_deg=0) == pytest.approx(0.0, abs=1e-9)
    assert unbalanced_weight(p, n, [0, 0, 0], tilt_deg=0, bound=0.5) == pytest.approx(0.5, rel=1e-6)
    assert unbalanced_weight(p, n, [0, 0, 0], tilt_deg=0, bound=0.25) == pytest.approx(0.75, rel=1e-6)
    assert unbalanced_weight(p, n, [0, 0, 0]) == pytest.approx(0.0, abs=1e-9)     # tilted too, within 5


def test_contacts_that_cannot_hold_are_graded_by_how_much_they_leave():
    """No contact leaves the whole weight; one pad pressing sideways can do no better than nothing
    (pressing adds as much sideways residual as its friction takes off the weight); a support
    from below leaves nothing. The grip LP calls the first two inf alike."""
    tilted = np.cos(np.deg2rad(15)) + np.sin(np.deg2rad(15))        # the L1 norm of a tilted weight
    assert unbalanced_weight(np.zeros((0, 3)), np.zeros((0, 3)), [0, 0, 0], tilt_deg=0) == 1.0
    assert unbalanced_weight(np.zeros((0, 3)), np.zeros((0, 3)), [0, 0, 0]) == pytest.approx(tilted)
    assert unbalanced_weight([[0.05, 0, 0]], [[-1.0, 0, 0]], [0, 0, 0], tilt_deg=0) == pytest.approx(1.0, rel=1e-6)
    assert unbalanced_weight([[0.05, 0, 0]], [[-1.0, 0, 0]], [0, 0, 0]) == pytest.approx(tilted, rel=1e-6)
    assert unbalanced_weight([[0, 0, -0.05]], [[0, 0, 1.0]], [0, 0, 0], tilt_deg=0) == pytest.approx(0.0, abs=1e-9)
    # two opposed pads 10 cm beside the centre of mass carry the weight but not its torque (point
    # contacts): inf grip, yet they leave less than nothing does, the torque over the torque scale
    # (the farthest arm, 0.112 m): 0.1 / 0.112
    side = np.array([[0.05, 0.1, 0], [-0.05, 0.1, 0]])
    inward = np.array([[-1.0, 0, 0], [1.0, 0, 0]])
    assert required_grip(side, inward, [0, 0, 0], tilt_deg=0) == np.inf
    assert unbalanced_weight(side, inward, [0, 0, 0], tilt_deg=0) == pytest.approx(0.1 / np.hypot(0.05, 0.1), rel=1e-6)
