"""Wilson intervals and the paired exact test behind the grasp report's Table 1 uncertainty."""
import pytest

from bigrasp.errors import InputError
from bigrasp.reporting.success_stats import paired_comparison, success_markdown, success_summary, wilson_interval


def test_wilson_interval_known_values():
    lo, hi = wilson_interval(5, 10)
    assert lo == pytest.approx(0.2366, abs=1e-4) and hi == pytest.approx(0.7634, abs=1e-4)
    lo, hi = wilson_interval(0, 10)        # a rate of 0 still has width (the normal approximation has none)
    assert lo == 0.0 and hi == pytest.approx(3.8415 / 13.8415, abs=1e-4)
    lo, hi = wilson_interval(10, 10)
    assert hi == pytest.approx(1.0) and lo == pytest.approx(1 - 3.8415 / 13.8415, abs=1e-4)


def test_wilson_interval_narrows_with_more_trials():
    small, large = wilson_interval(4, 8), wilson_interval(40, 80)
    assert large[1] - large[0] < small[1] - small[0]


@pytest.mark.parametrize("k,n", [(1, 0), (-1, 4), (5, 4)])
def test_wilson_interval_rejects_bad_counts(k, n):
    with pytest.raises(InputError):
        wilson_interval(k, n)


def _rows(ours, single):
    return ([{"method": "ours", "object": f"o{i}", "success": s} for i, s in enumerate(ours)]
            + [{"method": "single-handed", "object": f"o{i}", "success": s} for i, s in enumerate(single)])


def test_summary_counts_and_intervals():
    summary = success_summary(_rows([1, 1, 0, 1], [0, 0, 0, 1]))
    assert summary.loc["ours", "successes"] == 3 and summary.loc["ours", "n"] == 4
    assert summary.loc["single-handed", "rate"] == 0.25
    lo, hi = wilson_interval(3, 4)
    assert summary.loc["ours", "ci_low"] == pytest.approx(lo) and summary.loc["ours", "ci_high"] == pytest.approx(hi)


def test_paired_comparison_exact_mcnemar():
    # six objects only ours lifted, none only single: p = 2 * 0.5**6
    res = paired_comparison(_rows([1] * 6 + [1, 0], [0] * 6 + [1, 0]), "ours", "single-handed")
    assert (res["only_ours"], res["only_single-handed"], res["both"], res["neither"]) == (6, 0, 1, 1)
    assert res["mcnemar_p"] == pytest.approx(0.03125)
    # equal discordant counts: no evidence either way
    assert paired_comparison(_rows([1, 0], [0, 1]), "ours", "single-handed")["mcnemar_p"] == pytest.approx(1.0)
    assert paired_comparison(_rows([1, 0], [1, 0]), "ours", "single-handed")["mcnemar_p"] == 1.0


def test_paired_comparison_uses_only_shared_objects():
    rows = _rows([1, 1], [0]) + [{"method": "ours", "object": "extra", "success": True}]
    assert paired_comparison(rows, "ours", "single-handed")["objects"] == 1


def test_paired_comparison_needs_both_methods():
    with pytest.raises(InputError, match="both"):
        paired_comparison(_rows([1, 0], []), "ours", "single-handed")


def test_markdown_lists_rate_interval_and_counts():
    rows = _rows([1, 1, 0, 1], [0, 0, 0, 1])
    md = success_markdown(success_summary(rows), paired_comparison(rows, "ours", "single-handed"))
    assert "| ours | 75% |" in md and "3/4" in md and "McNemar" in md


def test_markdown_lists_every_paired_test_given():
    rows = _rows([1, 1, 0, 1], [0, 0, 0, 1])
    rows += [{"method": "ours + sim check", "object": f"o{i}", "success": s} for i, s in enumerate([1, 1, 1, 1])]
    pairs = [paired_comparison(rows, "ours", "single-handed"), paired_comparison(rows, "ours + sim check", "ours")]
    md = success_markdown(success_summary(rows), pairs)
    assert md.count("McNemar") == 2
    assert "only ours + sim check lifted 1, only ours 0, both 3" in md
    assert success_markdown(success_summary(rows), []).count("McNemar") == 0
