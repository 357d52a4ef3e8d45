"""The lift's stability measure (bigrasp.grasp.lift_repeats) and the grip bounds (bigrasp.sim.grip)."""
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import bigrasp.grasp.lift_repeats as lr
from bigrasp.grasp.types import HandGrasp
from bigrasp.hands.model import build_hand
from bigrasp.sim.grip import closing_targets, grip_limits, joint_levers
from bigrasp.sim.lift import LiftConfig


def _grasp(side="right"):
    return HandGrasp(side, np.array([0.1, 0.0, 0.05]), Rotation.from_euler("xyz", [10, 20, 30], degrees=True).as_quat(),
                     np.zeros(20))


def test_perturbed_poses_stay_within_the_bounds_about_the_palm_centre():
    rng = np.random.default_rng(0)
    g = _grasp()
    centre = build_hand("right").palm_box_center
    rot0 = Rotation.from_quat(g.quaternion)
    for _ in range(200):
        m = lr.perturbed(g, rng, 0.002, 2.0)
        turn = Rotation.from_quat(m.quaternion) * rot0.inv()
        assert np.degrees(turn.magnitude()) <= 2.0 + 1e-9
        c0 = g.position + rot0.apply(centre)
        c1 = m.position + Rotation.from_quat(m.quaternion).apply(centre)
        assert np.linalg.norm(c1 - c0) <= 0.002 + 1e-9            # the palm centre moves by the shift alone
    still = lr.perturbed(g, rng, 0.0, 0.0)
    assert np.allclose(still.position, g.position) and np.allclose(still.quaternion, g.quaternion)


@pytest.mark.parametrize("single, repeats, agrees", [
    (True, [True, True, False], True), (False, [True, True, False], False), (False, [False] * 4, True),
    (True, [True, False], False), (False, [True, False], False)])       # a tie has no majority
def test_agreement_with_the_majority(single, repeats, agrees):
    assert lr.agrees_with_majority(single, repeats) is agrees


def test_repeats_alternate_the_load_order_and_seat_each_perturbed_pose(monkeypatch):
    seen, seated = [], []

    def fake_lift(mesh, grasps, urdfs, cfg, **kw):
        seen.append(cfg.reverse_load_order)
        return SimpleNamespace(success=len(seen) != 2, outcome="lifted" if len(seen) != 2 else "dropped")

    monkeypatch.setattr(lr, "lift_test", fake_lift)
    out = lr.repeat_lifts("m.obj", [_grasp("left"), _grasp()], {}, LiftConfig(), mass=1.0, grips=None, n=4,
                          max_shift=0.002, max_turn_deg=2.0, seed=0, seat=lambda g: seated.append(g) or g)
    assert seen == [False, True, False, True] and len(seated) == 4
    fields = lr.repeat_fields(SimpleNamespace(success=True, outcome="lifted"), out)
    assert fields == {"lift_rate": 0.75, "lift_repeats": 4, "lift_agrees": True, "repeats_feasible": True,
                      "repeat_outcomes": "lifted,dropped,lifted,lifted"}


def test_levers_and_torques_follow_the_hand_geometry():
    model = build_hand("right")
    lever, chain, flex = joint_levers(model)
    names = model.joint_names
    i_mcp, i_pip, i_dip = (names.index(f"right_index_{j}") for j in ("mcp", "pip", "dip"))
    assert lever[i_mcp] > lever[i_pip] > lever[i_dip] > 0
    assert lever[i_mcp] == pytest.approx(0.19 * (0.245 + 0.143 + 0.097), abs=0.01)   # segments to the tip
    assert len(set(chain)) == 5 and flex.sum() == 15
    g = grip_limits(model, 8.0)
    assert g.torque[i_mcp] == pytest.approx(8.0 * lever[i_mcp])
    assert g.torque[names.index("right_index_mcp_abd")] == pytest.approx(0.5 * g.torque[i_mcp])


def test_closing_targets_move_the_tip_in_by_the_depth_and_keep_off_the_limits():
    model = build_hand("right")
    g = grip_limits(model, 8.0)
    q = np.where(g.flexion, 0.3, 0.0)
    t = closing_targets(q, g, model.lower, model.upper, 0.005, 0.05)
    idx = np.flatnonzero((g.chain == 0) & g.flexion)
    assert np.allclose(t[idx] - 0.3, 0.005 / g.lever[idx].sum())          # the same angle on every joint of the chain
    assert np.allclose(t[~g.flexion], np.clip(0.0, model.lower[~g.flexion] + 0.05, model.upper[~g.flexion] - 0.05))
    at_limit = closing_targets(model.upper.copy(), g, model.lower, model.upper, 0.005, 0.05)
    assert np.all(at_limit <= model.upper - 0.05 + 1e-12)          # never driven into a limit
