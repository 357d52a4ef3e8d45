"""The promotion rule and the data fingerprint of scheduled re-training."""
from __future__ import annotations

import numpy as np
import pytest

from bigrasp.errors import InputError
from bigrasp.promotion import Decision, PromotionRule, RetrainConfig, data_files, data_fingerprint, decide

RULE = PromotionRule()


def _m(bcacr: float, ok: float | None = None) -> dict:
    return {"test/bcacr": bcacr, **({} if ok is None else {"test/balance_ok_rate": ok})}


def test_better_candidate_is_promoted():
    d = decide(_m(0.8), _m(0.6), RULE)
    assert d == Decision(True, d.reason) and "better" in d.reason


def test_worse_candidate_keeps_champion():
    d = decide(_m(0.5), _m(0.6), RULE)
    assert not d.promote and "worse" in d.reason and "0.5000" in d.reason and "0.6000" in d.reason


def test_equal_candidate_is_promoted():
    assert decide(_m(0.6, 0.5), _m(0.6, 0.5), RULE).promote
    assert decide(_m(0.6), _m(0.6), RULE).promote


def test_no_champion_promotes():
    d = decide(_m(0.1), None, RULE)
    assert d.promote and "no champion" in d.reason


def test_nan_or_missing_candidate_keeps_champion():
    assert not decide(_m(float("nan")), _m(0.6), RULE).promote
    assert not decide({}, _m(0.6), RULE).promote
    assert decide(_m(0.4), _m(float("nan")), RULE).promote   # an unmeasured champion is replaced


def test_tolerance_and_direction():
    assert decide(_m(0.55), _m(0.6), PromotionRule(tolerance=0.1)).promote
    assert not decide(_m(0.45), _m(0.6), PromotionRule(tolerance=0.1)).promote
    lower = PromotionRule(metric="test/balance_distance", higher_is_better=False, secondary=None)
    assert decide({"test/balance_distance": 0.1}, {"test/balance_distance": 0.2}, lower).promote
    assert not decide({"test/balance_distance": 0.3}, {"test/balance_distance": 0.2}, lower).promote


def test_tie_broken_by_secondary():
    d = decide(_m(0.6, 0.2), _m(0.6, 0.9), RULE)
    assert not d.promote and "balance_ok_rate" in d.reason
    assert decide(_m(0.6, 0.9), _m(0.6, 0.2), RULE).promote
    assert decide(_m(0.7, 0.1), _m(0.6, 0.9), RULE).promote   # secondary only breaks ties


def _folder(tmp_path):
    d = tmp_path / "meshes"
    (d / "mug").mkdir(parents=True)
    (d / "mug" / "a.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (d / "mug" / "a.labels.txt").write_text("0 0 0 1\n1 0 0 2\n")
    (d / "README.md").write_text("notes\n")
    np.savez(d / "rec.npz", x=np.arange(5))
    return d


def test_fingerprint_changes_with_labels_not_with_unrelated_files(tmp_path):
    d = _folder(tmp_path)
    fp = data_fingerprint(d)
    assert len(fp) == 16 and fp == data_fingerprint(d)
    (d / "README.md").write_text("other notes\n")
    (d / "preview.png").write_bytes(b"\x89PNG fake")
    (d / ".hidden.obj").write_text("junk")
    assert data_fingerprint(d) == fp
    (d / "mug" / "a.labels.txt").write_text("0 0 0 1\n1 0 0 1\n")   # a corrected annotation, same size
    fp2 = data_fingerprint(d)
    assert fp2 != fp
    (d / "mug" / "b.stl").write_bytes(b"solid x\nendsolid x\n")    # a new object
    assert data_fingerprint(d) != fp2
    assert [r[0] for r in data_files(d)] == ["mug/a.labels.txt", "mug/a.obj", "mug/b.stl", "rec.npz"]


def test_fingerprint_of_npz_is_by_content(tmp_path):
    d = _folder(tmp_path)
    fp = data_fingerprint(d)
    np.savez(d / "rec.npz", x=np.arange(5))           # the same arrays rewritten
    assert data_fingerprint(d) == fp
    np.savez(d / "rec.npz", x=np.arange(6))
    assert data_fingerprint(d) != fp


def test_fingerprint_of_missing_folder_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="no such folder"):
        data_fingerprint(tmp_path / "nope")


def test_negative_tolerance_demands_a_margin():
    rule = RetrainConfig(tolerance=-0.05).rule()
    assert rule == PromotionRule(tolerance=-0.05)
    d = decide(_m(0.62), _m(0.6), rule)
    assert not d.promote and "margin" in d.reason
    assert decide(_m(0.66), _m(0.6), rule).promote
