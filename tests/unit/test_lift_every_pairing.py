"""The analysis half of ``scripts/lift_every_pairing.py``: the choice a metric makes among lifted
pairings, its within-object AUC, and the squeeze-limited grip LP, on cases with known answers."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "lift_every_pairing.py"


@pytest.fixture(scope="module")
def tool():
    spec = importlib.util.spec_from_file_location("lift_every_pairing", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _row(obj, rank, success, score):
    return {"method": "ours", "object": obj, "rank": rank, "success": success, "s": score}


def test_choice_rate_counts_objects_whose_best_scored_pairing_lifts(tool):
    rows = [_row("a", 0, False, 1.0), _row("a", 1, True, 2.0),     # the metric picks rank 1: lifts
            _row("b", 0, True, 1.0), _row("b", 1, False, 1.0),     # a tie goes to rank 0: lifts
            _row("c", 0, False, 3.0), _row("c", 1, True, 0.0)]     # picks rank 0: fails
    assert tool.choice_rate(rows, lambda r: r["s"]) == (2, 3)


def test_within_object_auc_averages_objects_with_both_outcomes(tool):
    rows = [_row("a", 0, True, 2.0), _row("a", 1, False, 1.0),       # AUC 1
            _row("b", 0, True, 1.0), _row("b", 1, False, 1.0),       # a tie: 0.5
            _row("c", 0, True, 5.0), _row("c", 1, True, 0.0)]        # one class only: left out
    auc, n = tool.within_object_auc(rows, lambda r: r["s"])
    assert n == 2 and auc == pytest.approx(0.75)


SIDES = np.array([[0.05, 0.0, 0.0], [-0.05, 0.0, 0.0]]), np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])


def test_two_palms_alone_cannot_squeeze_but_two_fingers_can(tool):
    # two opposite contacts at the centre's height, mu 0.5: each must press 1/(2 mu) = 1 weight
    # for the vertical weight (more for the tilted ones); with no motor behind them (palms, NaN
    # push) the passive total of 2 weights exceeds the allowance of 1: inf
    p, n = SIDES
    palms = tool.squeeze_grip(p, n, np.array([np.nan, np.nan]), np.zeros(3))
    fingers = tool.squeeze_grip(p, n, np.array([0.9, 0.9]), np.zeros(3))
    palm_and_finger = tool.squeeze_grip(p, n, np.array([np.nan, 0.9]), np.zeros(3))
    assert palms == np.inf
    assert fingers == pytest.approx(palm_and_finger) and 1.0 < fingers < 1.5
    vertical = tool.squeeze_grip(p, n, np.array([0.9, 0.9]), np.zeros(3), tilt_deg=0.0)
    assert vertical == pytest.approx(1.0, rel=1e-6)
    # a larger allowance lets the palms' preload carry it, as the unconstrained LP would
    assert tool.squeeze_grip(p, n, np.array([np.nan, np.nan]), np.zeros(3), allowance=5.0) == pytest.approx(fingers)


def test_a_palm_under_the_object_carries_it_without_squeeze(tool):
    p = np.array([[0.03, 0, -0.05], [-0.03, 0, -0.05], [0, 0.03, -0.05], [0, -0.03, -0.05]])
    n = np.tile([0.0, 0.0, 1.0], (4, 1))
    # four contacts share the vertical weight: a quarter each
    assert tool.squeeze_grip(p, n, np.full(4, np.nan), np.zeros(3), tilt_deg=0.0) == pytest.approx(0.25, rel=1e-6)
    assert np.isfinite(tool.squeeze_grip(p, n, np.full(4, np.nan), np.zeros(3)))


def test_lp_scores_rank_deep_or_unholdable_pairings_last(tool):
    hand = {"points": SIDES[0].tolist(), "normals": SIDES[1].tolist(), "push": [0.9, 0.9], "penetration": 0.0,
            "thumb_opposed": True}
    ok = {"center": [0, 0, 0], "hands": [hand]}
    deep = {"center": [0, 0, 0], "hands": [{**hand, "penetration": 0.004}]}
    one_side = {"center": [0, 0, 0], "hands": [{**hand, "points": SIDES[0][:1].tolist(),
                                                "normals": SIDES[1][:1].tolist(), "push": [0.9]}]}
    score = tool.metrics()["grip, mu 0.5, tilt 15 (as the study)"]
    assert score(ok)[-1] > -1.5 and score(deep)[-1] == score(one_side)[-1] == -1e9
    # the study's tiers first: a single hand in force closure (Q1 > 0, grip at most 4 weights)
    # before an opposed one that is not, whatever the LP's score
    closed = {**one_side, "q1": 0.01, "grip": 3.0, "hands": [{**one_side["hands"][0], "thumb_opposed": False}]}
    assert score(closed) > score({**ok, "q1": 0.0, "grip": 0.5}) > score({**ok, "q1": 0.01, "grip": 5.0, "hands": [
        {**hand, "thumb_opposed": False}]})


def _pinch_row(links, push, mass, points=SIDES[0], normals=SIDES[1]):
    hand = {"side": "right", "points": np.asarray(points).tolist(), "normals": np.asarray(normals).tolist(),
            "links": links, "push": push, "penetration": 0.0, "thumb_opposed": True}
    return {"center": [0, 0, 0], "mass": mass, "hands": [hand]}


def test_motor_balance_of_a_pinch_whose_fingers_press_exactly_their_motor_force(tool):
    # thumb and index opposite at the centre's height, each pressing 8 N = 2 weights: friction
    # (mu 0.5) carries the vertical weight; a load tilted along the pinch axis needs the two
    # normal forces to differ, which equal motor forces cannot: sin 15 deg of it stays unbalanced
    row = _pinch_row(["right_thumb_distal", "right_index_distal"], [0.9, 0.9], mass=8.0 / (2 * 9.81))
    assert tool.motor_balance(row, tilt_deg=0.0) == pytest.approx(0.0, abs=1e-9)
    assert tool.motor_balance(row) == pytest.approx(np.sin(np.deg2rad(15.0)), rel=1e-6)
    assert tool.motor_balance(row, equal=False) == pytest.approx(0.0, abs=1e-9)   # at most 8 N: they can differ
    # a contact that closing draws off carries nothing: the thumb alone holds no weight
    drawn = _pinch_row(["right_thumb_distal", "right_index_distal"], [0.9, -0.5], mass=8.0 / (2 * 9.81))
    assert tool.motor_balance(drawn, tilt_deg=0.0) > 0.5


def test_motor_balance_lets_the_arm_carry_a_palm_under_the_object(tool):
    p = np.array([[0.03, 0, -0.05], [-0.03, 0, -0.05], [0, 0.03, -0.05], [0, -0.03, -0.05]])
    row = _pinch_row(["right_palm"] * 4, [None] * 4, mass=1.0, points=p, normals=np.tile([0.0, 0.0, 1.0], (4, 1)))
    assert tool.motor_balance(row, tilt_deg=0.0) == pytest.approx(0.0, abs=1e-9)
    # an arm bound below the weight leaves the rest of it
    assert tool.motor_balance(row, tilt_deg=0.0, arm_force=0.5 * 9.81) == pytest.approx(0.5, rel=1e-6)


def test_the_grip_with_a_finger_lost(tool):
    thumb_two_fingers = _pinch_row(["right_thumb_distal", "right_index_distal", "right_middle_distal"],
                                   [0.9, 0.9, 0.9], mass=1.0, points=[[0.05, 0, 0], [-0.05, 0, 0.01], [-0.05, 0, -0.01]],
                                   normals=[[-1.0, 0, 0], [1.0, 0, 0], [1.0, 0, 0]])
    # (the vertical weight: each thumb-finger line crosses the vertical through the centre)
    assert np.isfinite(tool.chain_out_grip(thumb_two_fingers, tilt_deg=0.0))   # either finger alone opposes the thumb
    thumb_one_finger = _pinch_row(["right_thumb_distal", "right_index_distal"], [0.9, 0.9], mass=1.0)
    assert tool.chain_out_grip(thumb_one_finger, tilt_deg=0.0) == np.inf      # without its index the thumb holds nothing


def test_an_unknown_object_is_named_before_anything_runs(tool, tmp_path, monkeypatch, capsys):
    import bigrasp.datasets

    class Dataset:
        def ids(self, split=None):
            return ["mug_016", "pan_016"] if split == "val" else ["mug_016", "pan_016", "mug_000"]

    monkeypatch.setattr(bigrasp.datasets, "load_dataset", lambda root: Dataset())
    with pytest.raises(SystemExit) as stop:
        tool.main(["--cache", str(tmp_path), "--data", "data", "--split", "val", "--objects", "mug_016,mug_000",
                   "--out", str(tmp_path / "out.jsonl")])
    assert stop.value.code == 2
    assert "--objects: not in the dataset split val: mug_000" in capsys.readouterr().err
    assert not (tmp_path / "out.jsonl").exists()
