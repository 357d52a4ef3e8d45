import math

import numpy as np
import pytest

from bigrasp.annotation.coverage import coverage_table, grasp_coverage, grasp_positions
from bigrasp.errors import InputError
from bigrasp.records import ObjectRecord


def _line(n=10):
    return np.stack([np.arange(n, dtype=float), np.zeros(n), np.zeros(n)], 1)


def test_known_case_threshold():
    pts = _line()
    s = np.array([0.9, 0.8, 0.75, 0.2, 0.1, 0.0, 0.7, 0.3, 0.95, 0.1])  # grasp: 0, 1, 2, 6, 8
    labels = np.array([1, 2, 0, 0, 0, 0, 1, 0, 0, 0])                  # covers 0, 1, 6
    assert grasp_coverage(pts, s, labels) == pytest.approx(3 / 5)


def test_top_k_and_dilation():
    pts = _line()
    s = np.array([0.9, 0.8, 0.75, 0.2, 0.1, 0.0, 0.7, 0.3, 0.95, 0.1])
    labels = np.array([1, 2, 0, 0, 0, 0, 1, 0, 0, 0])
    assert grasp_coverage(pts, s, labels, top_k=2) == pytest.approx(0.5)  # points 8, 0
    # a radius of 1.5 also covers the neighbours 2, 5 and 7 of the labelled points
    assert grasp_coverage(pts, s, labels, radius=1.5) == pytest.approx(4 / 5)
    assert list(np.flatnonzero(grasp_positions(s, top_k=3))) == [0, 1, 8]


def test_empty_grasp_set_is_nan_and_bad_shapes_raise():
    pts = _line()
    assert math.isnan(grasp_coverage(pts, np.zeros(10), np.ones(10)))
    with pytest.raises(InputError):
        grasp_coverage(pts, np.zeros(9), np.zeros(10))


def _record(i, category, labels):
    pts = _line().astype(np.float32)
    s = np.array([1.0] * 4 + [0.0] * 6, dtype=np.float32)
    return ObjectRecord(id=str(i), category=category, split="train", points=pts, normals=pts * 0,
                        part_ids=np.zeros(10, np.int64), saliency=s, labels=np.asarray(labels),
                        center=np.zeros(3), scale=9.0, mesh_path="")


def test_coverage_table_per_category():
    records = [
        _record(0, "mug", [1, 1, 1, 1, 0, 0, 0, 0, 0, 0]),   # 1.0
        _record(1, "mug", [1, 2, 0, 0, 0, 0, 0, 0, 0, 0]),   # 0.5
        {"category": "pan", "coverage": 0.25},
        {"category": "pan", "coverage": float("nan")},       # skipped
    ]
    table = coverage_table(records)
    assert table.loc["mug", "mean"] == pytest.approx(0.75)
    assert table.loc["mug", "std"] == pytest.approx(np.std([1.0, 0.5], ddof=1))
    assert table.loc["mug", "n"] == 2 and table.loc["pan", "n"] == 1
    assert list(table.columns) == ["mean", "std", "n"]
