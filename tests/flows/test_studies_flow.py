"""The three studies of the paper's Sec. 4.3 end to end at toy size: a parent run in
`bigrasp-studies`, one child per arm tagged with the study and arm, and the table."""
from __future__ import annotations

from pathlib import Path

import mlflow
import numpy as np
import pandas as pd
import pytest

from bigrasp import tracking
from bigrasp.experiments.single_hand import left_hand_saliency, stack_maps
from bigrasp.flows.config import compose

from .toy import TOY


def _study(name: str, *extra: str) -> dict:
    from bigrasp.flows.studies import run_study

    cfg, yaml = compose([*TOY, "data.objects_per_category=2", "data.train_per_category=1",
                         f"+study={name}", *extra])
    return run_study(cfg, yaml)


def _children(result: dict) -> dict[str, mlflow.entities.Run]:
    tracking.configure()
    exp = mlflow.get_experiment_by_name("bigrasp-studies")
    runs = mlflow.MlflowClient().search_runs([exp.experiment_id], f"tags.mlflow.parentRunId = '{result['run_id']}'")
    return {r.data.tags["arm"]: r for r in runs}


def _table(result: dict) -> pd.DataFrame:
    return pd.read_csv(result["report"]["csv"], index_col="variant")


def test_single_hand_study_compares_stacked_sspn_with_the_joint_model(prefect_harness, isolated_home):
    result = _study("single_hand", "data.name=toystudy")
    kids = _children(result)
    assert set(kids) == {"joint", "stacked_single_hand"}
    assert all(r.data.tags["study"] == "single_hand" and "test/bcacr" in r.data.metrics for r in kids.values())
    assert list(_table(result).index) == ["joint", "stacked_single_hand"]
    stacked = next(r for r in result["results"] if r["name"] == "stacked_single_hand")
    assert "sspn-left" in stacked["computed"] and "sspn" not in stacked["computed"]  # the right SSPN is shared
    assert Path(result["report"]["html"]).is_file()


@pytest.mark.slow
def test_robustness_study_trains_on_disturbed_and_tests_on_clean(prefect_harness, isolated_home):
    result = _study("robustness", "data.name=toyrobust")
    kids = _children(result)
    assert set(kids) == {"clean", "disturbed_full", "disturbed_no_lp_no_refinement"}
    p = {a: r.data.params for a, r in kids.items()}
    assert p["clean"]["data.disturbed"] == "False" and p["disturbed_full"]["data.disturbed"] == "True"
    assert p["disturbed_no_lp_no_refinement"]["train.bspn.use_lp"] == "False"
    assert p["disturbed_no_lp_no_refinement"]["inference.use_refinement"] == "False"
    assert len(list((isolated_home / "data").glob("toyrobust-*"))) == 1  # one disturbed dataset for both arms


@pytest.mark.slow
def test_generalisation_study_trains_on_mugs_and_tests_the_rest(prefect_harness, isolated_home):
    result = _study("generalisation", "data.name=toygen")
    kids = _children(result)
    assert set(kids) == {"after_refinement", "before_refinement"}
    assert all(not any(k.startswith("test/mug/") for k in r.data.metrics) for r in kids.values())
    assert all("test/pan/bcacr" in r.data.metrics for r in kids.values())


def test_stacked_maps_and_left_hand_saliency():
    stacked, labels = stack_maps(np.array([0.9, 0.1, 0.6, 0.0]), np.array([0.1, 0.8, 0.6, 0.0]))
    np.testing.assert_allclose(stacked, [1.0 / 1.2, 0.9 / 1.2, 1.0, 0.0])
    assert labels.tolist() == [1, 2, 0, 0]
    from bigrasp.annotation.bimanual import BimanualConfig
    from bigrasp.records import ObjectRecord

    rec = ObjectRecord("x", "mug", "train", np.zeros((4, 3), np.float32), np.zeros((4, 3), np.float32),
                       -np.ones(4, np.int64), np.zeros(4, np.float32), np.zeros(4, np.int64), np.zeros(3), 1.0, "")
    assert left_hand_saliency(rec, 0, BimanualConfig()).tolist() == [0.0] * 4  # no parts: nothing to mark
