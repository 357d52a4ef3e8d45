"""The grip that gravity asks of a contact set (``bigrasp.grasp.wrench_lp``), against answers by hand."""
import numpy as np
import pytest

from bigrasp.grasp.wrench_lp import required_grip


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
