"""Scheduled re-training end to end at toy size: promote with no champion, skip unchanged data,
keep the champion against a candidate that must beat it by an impossible margin."""
from __future__ import annotations

import numpy as np
import pytest

from bigrasp.datasets import load_dataset

# the toy profile cut to one category, one train and one test object: the whole retrain in ~20 s
TOY = ["profile=toy", "data.categories=[mug]", "data.objects_per_category=2", "data.train_per_category=1",
       "train.bspn.K=1", "train.bspn.M=1", "train.bspn.m=1", "train.bspn.gt_per_point=64",
       "inference.refine.max_iters=5", "inference.contacts.n_init=1"]


def toy_overrides(name: str, mlruns) -> list[str]:
    """A private dataset name and MLflow store, so the registry starts with no champion."""
    return TOY + [f"data.name={name}", f"tracking.root={mlruns}"]


def _retrain(overrides: list[str]) -> dict:
    from bigrasp.flows.config import compose
    from bigrasp.flows.retrain import retrain_flow

    cfg, yaml = compose(overrides)
    return retrain_flow(cfg, yaml)


def _tags(run_id: str) -> dict:
    from mlflow.tracking import MlflowClient

    return MlflowClient().get_run(run_id).data.tags


def _correct_test_labels(root) -> None:
    """A 'corrected annotation': the test object's hands swapped."""
    ds = load_dataset(root)
    oid = ds.ids("test")[0]
    rec = ds.record(oid)
    rec.labels = np.where(rec.labels == 1, 2, np.where(rec.labels == 2, 1, rec.labels))
    rec.save(root / f"{oid}.npz")


@pytest.mark.slow
def test_retrain_promotes_skips_and_keeps(prefect_harness, isolated_home, tmp_path):
    from bigrasp import tracking

    base = toy_overrides("retrain-toy", tmp_path / "mlruns")
    first = _retrain(base)
    assert first["decision"] == "promote" and first["reason"] == "no champion yet"
    assert first["champion_version_before"] == "none" and first["champion_version_after"] == "1"
    assert tracking.champion_version() == "1"
    assert "test/bcacr" in first["candidate_metrics"]
    tags = _tags(first["run_id"])
    assert tags["decision"] == "promote" and tags["candidate_version"] == "1"
    assert tags["data_fingerprint"] == first["fingerprint"]
    assert tracking.run_metrics(first["run_id"])["retrain/promoted"] == 1.0

    second = _retrain(base)
    assert second["decision"] == "skipped" and first["run_id"] in second["reason"]
    assert second["fingerprint"] == first["fingerprint"] and "candidate_version" not in second
    assert _tags(second["run_id"])["decision"] == "skipped"

    _correct_test_labels(isolated_home / "data" / "retrain-toy")
    third = _retrain(base + ["retrain.tolerance=-1.0"])     # must beat the champion by 1.0 BCACR
    assert third["fingerprint"] != first["fingerprint"]
    assert third["decision"] == "keep" and third["candidate_version"] == "2"
    assert third["champion_version_before"] == "1" and third["champion_version_after"] == "1"
    assert tracking.champion_version() == "1"                # the alias did not move
    tags = _tags(third["run_id"])
    assert tags["decision"] == "keep" and tags["reason"] == third["reason"]
    assert tags["champion_metrics"].startswith("re-evaluated")
    metrics = tracking.run_metrics(third["run_id"])
    assert metrics["retrain/promoted"] == 0.0 and "champion/test/bcacr" in metrics
    assert metrics["champion/test/bcacr"] == pytest.approx(third["champion_metrics"]["test/bcacr"])


def test_unknown_retrain_key_is_an_input_error(prefect_harness, isolated_home, tmp_path):
    from bigrasp.errors import InputError

    with pytest.raises(InputError, match="retrain.no_such"):
        _retrain(toy_overrides("retrain-bad", tmp_path / "mlruns") + ["+retrain.no_such=1"])


def test_a_champion_that_cannot_be_scored_is_an_error_not_a_silent_switch(monkeypatch, tmp_path):
    """retrain compares candidate and champion on the same split or not at all: a champion that
    cannot be re-evaluated stops the decision (nothing promoted) instead of falling back to the
    metrics its own run recorded, possibly on another split; that fallback is opt-in."""
    import bigrasp.flows.retrain as FR
    from bigrasp.errors import InputError

    def missing(*args, **kwargs):
        raise LookupError("no such model version")

    monkeypatch.setattr(FR.R, "download_champion_task", missing)
    with pytest.raises(InputError, match="champion version 3.*cannot be scored.*no such model version"):
        FR._champion_metrics({}, {"reevaluate_champion": True}, {}, [], "3", tmp_path)
    monkeypatch.setattr(FR.R, "champion_metrics_task", lambda version: {"test/bcacr": 0.5})
    metrics, source = FR._champion_metrics({}, {"reevaluate_champion": False}, {}, [], "3", tmp_path)
    assert metrics == {"test/bcacr": 0.5} and source.startswith("recorded by its run")
