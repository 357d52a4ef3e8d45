"""The lift physics summary of the run report (bigrasp.reporting.lift_physics)."""
import pytest

from bigrasp.reporting.lift_physics import (cross_sim_disagreements, lift_physics_markdown, lift_physics_metrics,
                                            save_lift_physics_picture)


def _rows():
    base = {"category": "mug", "start_ground_penetration_mm": 0.0}
    return [
        {**base, "object": "a", "method": "ours", "success": True, "outcome": "lifted", "push_ok": True,
         "start_penetration_mm": 0.5, "grip_hold_over_weight": 10.0,
         "held_support_over_weight": 0.98, "press_over_weight": 4.0, "release_slip_mm": 0.2, "release_turn_deg": 0.5,
         "tilt_deg": 3.0, "lift_agrees": True, "sims_agree": True, "repeats_feasible": True, "both_feasible": True},
        {**base, "object": "b", "method": "ours", "success": True, "outcome": "lifted", "push_ok": False,
         "start_penetration_mm": 1.5, "grip_hold_over_weight": 30.0,
         "held_support_over_weight": 1.02, "press_over_weight": 0.0, "release_slip_mm": 0.8, "release_turn_deg": 1.0,
         "tilt_deg": 9.0, "lift_agrees": False, "sims_agree": True, "repeats_feasible": True, "both_feasible": True},
        {**base, "object": "c", "method": "single", "success": False, "outcome": "infeasible", "push_ok": None,
         "start_penetration_mm": 6.0, "grip_hold_over_weight": None, "release_slip_mm": None,
         "release_turn_deg": None, "tilt_deg": 0.0, "lift_agrees": True, "sims_agree": False,
         "mujoco_outcome": "lifted", "repeats_feasible": False, "both_feasible": False},
        {"object": "d", "method": "ours", "q1_opt": 0.1},            # not simulated: left out
    ]


def test_metrics_have_the_known_values():
    m = lift_physics_metrics(_rows())
    assert m["sim/agreement_rate"] == pytest.approx(2 / 3)
    assert m["sim/cross_sim_agreement"] == pytest.approx(2 / 3)
    assert m["sim/agreement_rate_feasible"] == 0.5 and m["sim/cross_sim_agreement_feasible"] == 1.0
    assert m["sim/infeasible_rate"] == pytest.approx(1 / 3)
    assert m["sim/grip_over_weight_median"] == 20.0 and m["sim/grip_over_weight_max"] == 30.0
    assert m["sim/start_penetration_max_mm"] == 6.0 and m["sim/start_penetration_max_feasible_mm"] == 1.5
    assert m["sim/held_support_median"] == pytest.approx(1.0)   # lifted trials only
    assert m["sim/press_over_weight_median"] == 2.0                   # an infeasible trial has none
    assert m["sim/release_slip_max_mm"] == 0.8 and m["sim/release_turn_max_deg"] == 1.0
    assert m["sim/push_success_rate_ours"] == 0.5 and m["sim/push_success_rate_single"] == 0.0
    assert all(0.0 <= m[k] <= 1.0 for k in m if "rate" in k or "agreement" in k)
    assert "PyBullet and MuJoCo agree: 0.667" in lift_physics_markdown(m)


def test_no_disturbance_test_gives_no_push_rate():
    rows = [{**r, "push_ok": None} for r in _rows()]
    assert not any(k.startswith("sim/push_success_rate") for k in lift_physics_metrics(rows))


def test_nothing_simulated_gives_no_metrics_and_no_picture(tmp_path):
    assert lift_physics_metrics([{"object": "d"}]) == {}
    assert save_lift_physics_picture([{"object": "d"}], tmp_path / "p.png") is None


def test_disagreements_list_both_outcomes_and_the_picture_is_drawn(tmp_path):
    d = cross_sim_disagreements(_rows())
    assert list(d["object"]) == ["c"] and d.iloc[0]["outcome"] == "infeasible"
    assert d.iloc[0]["mujoco_outcome"] == "lifted"
    path = save_lift_physics_picture(_rows(), tmp_path / "p.png")
    assert path.stat().st_size > 5000
