import math

import numpy as np
import pytest

from bigrasp.errors import InputError
from bigrasp.metrics import bcacr, category_table, contact_scores, evaluate_object


def test_bcacr_counts_annotated_points_above_tau_over_annotated_count():
    labels = np.array([1, 1, 2, 2, 0, 0, 0, 1])
    b = np.array([0.9, 0.7, 0.2, 0.8, 0.95, 0.1, 0.7, 0.69])
    # annotated: idx 0,1,2,3,7 -> C = 5; of those b >= 0.7: 0,1,3 -> C_cover = 3
    assert bcacr(b, labels, tau_c=0.7) == pytest.approx(3 / 5)


def test_bcacr_is_a_recall_a_map_that_is_high_everywhere_scores_one():
    labels = np.array([0, 0, 1, 2, 0])
    assert bcacr(np.ones(5), labels) == 1.0
    assert bcacr(np.zeros(5), labels) == 0.0


def test_bcacr_without_annotations_is_nan_and_bad_labels_raise():
    assert math.isnan(bcacr(np.ones(3), np.zeros(3, int)))
    with pytest.raises(InputError):
        bcacr(np.ones(3), np.array([0, 3, 1]))
    with pytest.raises(InputError):
        bcacr(np.ones(4), np.array([0, 1, 1]))


def test_contact_scores_known_answer():
    labels = np.array([1, 1, 1, 2, 2, 0, 0, 0])
    s = contact_scores(pred_left_idx=[3, 5], pred_right_idx=[0, 1, 3], labels=labels, n=8)
    # left: pred {3,5}, gt {3,4}: tp 1 -> P 1/2, R 1/2, IoU 1/3
    assert (s["left_precision"], s["left_recall"], s["left_iou"]) == pytest.approx((0.5, 0.5, 1 / 3))
    # right: pred {0,1,3}, gt {0,1,2}: tp 2 -> P 2/3, R 2/3, IoU 2/4
    assert (s["right_precision"], s["right_recall"], s["right_iou"]) == pytest.approx((2 / 3, 2 / 3, 0.5))
    # combined: tp 3, pred 5, gt 5 -> P 3/5, R 3/5, IoU 3/7
    assert (s["precision"], s["recall"], s["iou"]) == pytest.approx((0.6, 0.6, 3 / 7))


def test_contact_scores_empty_prediction_has_nan_precision_and_zero_recall():
    s = contact_scores([], [0], np.array([1, 2, 0]), 3)
    assert math.isnan(s["left_precision"]) and s["left_recall"] == 0.0
    assert s["right_precision"] == 1.0
    with pytest.raises(InputError):
        contact_scores([5], [], np.array([1, 2, 0]), 3)


def test_evaluate_object_flat_row_with_balance():
    labels = np.array([1, 2, 0, 0])
    row = evaluate_object(np.array([0.9, 0.8, 0.1, 0.1]), labels, pred_left_idx=[1], pred_right_idx=[0],
                          left_center=[-0.5, 0.0, 0.3], right_center=[0.5, 0.1, 0.0],
                          object_id="m1", category="mug")
    assert row["id"] == "m1" and row["category"] == "mug" and row["bcacr"] == 1.0
    assert row["iou"] == 1.0
    assert row["balance_distance"] == pytest.approx(0.05)
    assert row["balance_ok"] == 1.0
    assert all(not isinstance(v, (list, dict, np.ndarray)) for v in row.values())


def test_category_table_per_category_means_and_overall_object_mean():
    rows = [{"category": "mug", "bcacr": 0.5, "iou": 0.2}, {"category": "mug", "bcacr": 1.0, "iou": 0.4},
            {"category": "pan", "bcacr": 0.2, "iou": float("nan")}]
    t = category_table(rows)
    assert list(t.index) == ["mug", "pan", "overall"]
    assert t.loc["mug", "bcacr"] == pytest.approx(0.75)
    assert t.loc["overall", "bcacr"] == pytest.approx(1.7 / 3)
    assert t.loc["overall", "iou"] == pytest.approx(0.3)  # nan skipped
    assert t.loc["mug", "n_objects"] == 2 and t.loc["overall", "n_objects"] == 3
    with pytest.raises(InputError):
        category_table([])
