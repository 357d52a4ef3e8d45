"""Tests for bigrasp.reporting.tables: Table 1 and ablation tables with known answers, markdown and CSV output."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from bigrasp.errors import InputError
from bigrasp.objects.parts import CATEGORIES
from bigrasp.reporting import ablation_table, mean_std_display, success_table, to_markdown_table, write_table_csv
from bigrasp.viz import save_grouped_bar_chart
from bigrasp.viz.charts import GROUP_COLORS

# The paper's Table 1, in percent, in CATEGORIES order.
PAPER_SINGLE = (80, 70, 75, 70, 50, 80, 70, 70)
PAPER_OURS = (100, 100, 100, 80, 90, 100, 90, 80)


def _grasp_rows(method: str, percents, n: int = 20) -> list[dict]:
    rows = []
    for category, pct in zip(CATEGORIES, percents):
        k = pct * n // 100
        rows += [{"method": method, "category": category, "success": i < k} for i in range(n)]
    return rows


def test_success_table_reproduces_paper_table1_means():
    rows = _grasp_rows("ours", PAPER_OURS) + _grasp_rows("single-handed", PAPER_SINGLE)
    table = success_table(rows)
    assert list(table.index) == ["single-handed", "ours"]  # fixed order, whatever the row order
    assert list(table.columns) == list(CATEGORIES) + ["mean"]
    np.testing.assert_allclose(table.loc["ours", list(CATEGORIES)], np.array(PAPER_OURS) / 100)
    assert table.loc["ours", "mean"] == pytest.approx(0.925)
    assert table.loc["single-handed", "mean"] == pytest.approx(0.70625)


def test_success_table_extra_method_and_missing_category():
    rows = _grasp_rows("ours", PAPER_OURS, n=4)
    rows += [{"method": "random", "category": "mug", "success": 1},
             {"method": "random", "category": "mug", "success": 0},
             {"method": "random", "category": "cad", "success": True}]
    table = success_table(rows)
    assert list(table.index) == ["ours", "random"]
    assert table.loc["random", "mug"] == 0.5 and table.loc["random", "cad"] == 1.0
    assert math.isnan(table.loc["random", "pot"])
    assert table.loc["random", "mean"] == pytest.approx(0.75)  # mean over the categories it was tested on


@pytest.mark.parametrize("rows, reason", [
    ([], "no rows"),
    ([{"method": "ours", "category": "mug"}], "lacks success"),
    ([{"method": "ours", "category": "teapot", "success": 1}], "unknown categories"),
    ([{"method": "ours", "category": "mug", "success": 0.5}], "0/1"),
])
def test_success_table_rejects_bad_rows(rows, reason):
    with pytest.raises(InputError, match=reason):
        success_table(rows)


def _ablation_rows() -> list[dict]:
    rows = []
    for i, variant in enumerate(["full", "baseline2", "baseline1", "mine"]):
        for seed, bump in enumerate((-1.0, 0.0, 1.0)):
            rows.append({"variant": variant, "seed": seed, "test/bcacr": 0.5 + 0.1 * i + 0.01 * bump,
                         "test/balance_distance": 2.0 + bump})
    rows.append({"variant": "baseline7", "seed": 0, "test/bcacr": 0.3, "test/balance_distance": 1.0})
    return rows


def test_ablation_table_mean_and_sample_std_over_seeds():
    table = ablation_table(_ablation_rows())
    assert list(table.index) == ["baseline1", "baseline2", "baseline7", "full", "mine"]
    assert list(table.columns) == ["test/bcacr_mean", "test/bcacr_std", "test/balance_distance_mean",
                                   "test/balance_distance_std", "n_seeds"]
    assert table.loc["full", "test/bcacr_mean"] == pytest.approx(0.5)
    assert table.loc["baseline1", "test/bcacr_mean"] == pytest.approx(0.7)
    assert table.loc["full", "test/bcacr_std"] == pytest.approx(0.01)            # ddof=1 of {-1, 0, 1} * 0.01
    assert table.loc["full", "test/balance_distance_std"] == pytest.approx(1.0)
    assert table.loc["full", "n_seeds"] == 3 and table.loc["baseline7", "n_seeds"] == 1
    assert math.isnan(table.loc["baseline7", "test/bcacr_std"])                 # one seed: undefined, not 0


def test_ablation_table_metric_selection_and_errors():
    table = ablation_table(_ablation_rows(), metrics=["test/bcacr"])
    assert list(table.columns) == ["test/bcacr_mean", "test/bcacr_std", "n_seeds"]
    with pytest.raises(InputError, match="twice"):
        ablation_table(_ablation_rows() + [{"variant": "full", "seed": 0, "test/bcacr": 0.0}])
    with pytest.raises(InputError, match="no metric"):
        ablation_table(_ablation_rows(), metrics=["test/missing"])
    with pytest.raises(InputError, match="lacks seed"):
        ablation_table([{"variant": "full", "test/bcacr": 0.1}])


def test_mean_std_display_text():
    shown = mean_std_display(ablation_table(_ablation_rows()), fmt="{:.2f}")
    assert shown.loc["full", "test/bcacr"] == "0.50 ± 0.01"
    assert shown.loc["baseline7", "test/bcacr"] == "0.30"  # no ± for a single seed
    assert list(shown.columns) == ["test/bcacr", "test/balance_distance", "n_seeds"]


def _parse_markdown(text: str) -> tuple[list[list[str]], str]:
    lines = text.strip().splitlines()
    return [[c.strip() for c in line.strip()[1:-1].split(" | ")] for line in lines], lines[1]


def test_to_markdown_table_cells_alignment_and_escaping():
    df = pd.DataFrame({"name": ["a|b", "c\nd"], "rate": [0.5, float("nan")], "n": [3, 4]},
                      index=pd.Index(["x", "y"], name="id"))
    rows, rule = _parse_markdown(to_markdown_table(df, "{:.1%}"))
    assert rows[0] == ["id", "name", "rate", "n"]
    assert rows[2] == ["x", "a\\|b", "50.0%", "3"]
    assert rows[3] == ["y", "c d", "–", "4"]
    cells = rule.strip("|").split("|")
    assert [c.endswith(":") for c in cells] == [False, False, True, True]  # numbers right-aligned
    assert len({len(line) for line in to_markdown_table(df).splitlines()}) == 1  # columns padded evenly
    no_index, _ = _parse_markdown(to_markdown_table(df, index=False))
    assert no_index[0] == ["name", "rate", "n"]


def test_write_table_csv_round_trip(tmp_path):
    table = success_table(_grasp_rows("ours", PAPER_OURS) + _grasp_rows("single-handed", PAPER_SINGLE))
    path = write_table_csv(table, tmp_path / "sub" / "table1.csv")
    back = pd.read_csv(path, index_col="method")
    pd.testing.assert_frame_equal(back, table, check_names=False)


def test_grouped_bar_chart_has_one_colour_per_method(tmp_path):
    table = success_table(_grasp_rows("ours", PAPER_OURS, 4) + _grasp_rows("single-handed", PAPER_SINGLE, 4))
    path = save_grouped_bar_chart(table, tmp_path / "table1.png", title="Table 1", ylabel="success rate")
    with Image.open(path) as im:
        px = np.asarray(im.convert("RGB"), dtype=np.int64)
    for color in GROUP_COLORS[:2]:
        rgb = np.array([int(color[i:i + 2], 16) for i in (1, 3, 5)])
        assert (np.abs(px - rgb).max(axis=2) < 10).sum() > 500
