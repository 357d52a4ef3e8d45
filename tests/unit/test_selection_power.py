"""The selection metric's ranking power (``bigrasp.reporting.selection_power``) on hand-made rows."""
import math

import pytest

from bigrasp.reporting.selection_power import auc, selection_metrics


def test_auc_is_one_for_a_perfect_ranking_a_half_for_ties_and_nan_without_both_classes():
    assert auc([3, 2, 1, 0], [True, True, False, False]) == 1.0
    assert auc([0, 1, 2, 3], [True, True, False, False]) == 0.0
    assert auc([1, 1], [True, False]) == 0.5
    assert math.isnan(auc([1, 2], [True, True]))


def test_selection_metrics_rank_small_grips_first_and_read_the_jittered_rate():
    rows = [{"method": "ours", "grip_required": 0.5, "lift_rate": 1.0, "success": False, "q1_opt": 0.1},
            {"method": "ours", "grip_required": 2.0, "lift_rate": 0.75, "success": True, "q1_opt": 0.0},
            {"method": "ours", "grip_required": float("inf"), "lift_rate": 0.0, "success": True, "q1_opt": 0.0},
            {"method": "single", "grip_required": 1.0, "lift_rate": None, "success": True, "q1_opt": 0.2},
            {"method": "single", "grip_required": 3.0, "lift_rate": None, "success": False, "q1_opt": 0.0,
             "thumb_opposed": True}]
    m = selection_metrics(rows)
    # lifted (rate >= 0.5): grips 0.5, 2.0 and 1.0 (single, by its one lift); not: inf, 3.0
    assert m["sim/selection_auc"] == 1.0
    assert m["sim/selection_auc_ours"] == 1.0 and m["sim/selection_auc_single"] == 1.0
    assert m["sim/q1_positive_rate_ours"] == pytest.approx(1 / 3) and m["sim/q1_positive_rate_single"] == 0.5
    assert m["sim/thumb_opposed_rate_single"] == 1.0 and "sim/thumb_opposed_rate_ours" not in m   # only where known
