"""The grasp stage's tables from trial rows (``bigrasp.reporting.grasp_tables``): Table 1 with its
intervals and paired tests, the metrics under each method's suffix, and no Table 1 without
single/ours rows."""
import pytest

from bigrasp.reporting.grasp_tables import metric_suffix, write_grasp_tables


def _rows():
    rows = []
    for k in range(4):
        for method, success in (("single", k == 0), ("ours", k < 3)):
            rows.append({"method": method, "object": f"mug_{k}", "category": "mug", "success": success,
                         "q1": 0.1 * k, "agreement": 0.5})
    return rows


def test_table1_its_intervals_and_the_paired_test_are_written(tmp_path):
    result, t1 = write_grasp_tables(_rows(), tmp_path / "grasp")
    assert list(t1.index) == ["single-handed", "ours"] and t1.loc["ours", "mean"] == pytest.approx(0.75)
    for key in ("trials_csv", "summary_csv", "table1_csv", "table1_png"):
        assert (tmp_path / "grasp" / result[key].rsplit("/", 1)[-1]).is_file()
    assert (tmp_path / "grasp" / "table1_intervals.csv").is_file() and "McNemar" in result["markdown"]
    m = result["metrics"]
    assert m["sim/mug/success_rate_bimanual"] == pytest.approx(0.75) and m["sim/success_rate_single"] == pytest.approx(0.25)
    assert 0.0 < m["sim/mcnemar_p_bimanual_vs_single"] <= 1.0
    assert m["sim/success_ci_low_bimanual"] < 0.75 < m["sim/success_ci_high_bimanual"]
    assert not any(k.startswith("sim/fresh_batch_share") for k in m)      # rows without a batch count


def test_the_share_of_trials_that_ran_fresh_batches_is_a_metric(tmp_path):
    rows = [{**r, "batches": 1 + (r["method"] == "single" and r["object"] in ("mug_1", "mug_2"))} for r in _rows()]
    m = write_grasp_tables(rows, tmp_path)[0]["metrics"]
    assert m["sim/fresh_batch_share_single"] == pytest.approx(0.5) and m["sim/fresh_batch_share_bimanual"] == 0.0


def test_without_single_or_ours_rows_there_is_no_table1(tmp_path):
    rows = [{**r, "method": "force_closure"} for r in _rows() if r["method"] == "single"]
    result, t1 = write_grasp_tables(rows, tmp_path)
    assert t1 is None and result["markdown"] == "" and "table1_csv" not in result
    assert result["metrics"]["sim/mug/success_rate_force_closure"] == pytest.approx(0.25)


def test_metric_suffixes():
    assert [metric_suffix(m) for m in ("ours", "single", "ours_checked", "two_slice")] == [
        "bimanual", "single", "bimanual_checked", "two_slice"]
