"""`bigrasp run` and `bigrasp predict` end to end at toy size."""
from __future__ import annotations

import json
from pathlib import Path

import mlflow
import pandas as pd
import numpy as np
import pytest

from bigrasp import tracking

from .toy import TOY, run_cli


@pytest.fixture(scope="session")
def toy_run(prefect_harness, isolated_home):
    code, out, err = run_cli("run", *TOY, "data.name=toyrun")
    assert code == 0, err[-2000:]
    return out


def test_run_trains_evaluates_reports_and_registers(toy_run, isolated_home):
    assert "test/bcacr" in toy_run
    report = Path(next(l.split(": ", 1)[1] for l in toy_run.splitlines() if l.startswith("report: ")))
    assert report.is_file() and report.with_name("report.png").is_file()
    text = report.read_text()
    assert "mug" in text and "pan" in text and "bcacr" in text
    tracking.configure()
    version = tracking.champion_version()
    assert version is not None
    mv = mlflow.MlflowClient().get_model_version("bigrasp", version)
    run = mlflow.get_run(mv.run_id)
    assert 0.0 <= run.data.metrics["test/bcacr"] <= 1.0
    assert 0.0 <= run.data.metrics["test/balance_ok_rate"] <= 1.0        # the output contacts'
    assert 0.0 <= run.data.metrics["test/balance_pair_ok_rate"] <= 1.0   # the refined pair's
    assert 0.0 <= run.data.metrics["sim/success_rate_bimanual"] <= 1.0
    assert 0.0 <= run.data.metrics["sim/success_rate_single"] <= 1.0
    assert 0.0 <= run.data.metrics["sim/success_rate_bimanual_checked"] <= 1.0   # the ours_checked row
    m = run.data.metrics   # equal objects per category: the Table 1 mean is the pooled rate
    assert m["sim/success_ci_low_bimanual"] <= m["sim/success_rate_bimanual"] <= m["sim/success_ci_high_bimanual"]
    assert 0.0 <= m["sim/mcnemar_p_bimanual_vs_single"] <= 1.0
    assert 0.0 <= m["sim/mcnemar_p_bimanual_checked_vs_bimanual"] <= 1.0   # the check against none
    assert "95 % interval (Wilson)" in text and "McNemar" in text
    # the lift test's own trust figures beside Table 1 (toy: 2 perturbed repeats, MuJoCo once)
    for key in ("sim/agreement_rate", "sim/cross_sim_agreement"):
        assert 0.0 <= m[key] <= 1.0
    assert m["sim/start_penetration_max_mm"] >= 0.0
    assert "Lift physics" in text and "lift_physics.png" in text
    viewer = report.parent / "grasp" / "grasps.html"         # the chosen grasps in 3D, linked from the report
    assert viewer.is_file() and "grasp/grasps.html" in text and "bigraspView" in viewer.read_text()
    # every trial row says whether its targets can be held at all (bigrasp.grasp.holdability)
    assert 0.0 <= m["sim/holdable_rate_bimanual"] <= 1.0 and 0.0 <= m["sim/holdable_rate_single"] <= 1.0
    # and how many optimiser batches its candidates came from (1 + fresh batches); the run logs the share
    trials = pd.read_csv(report.parent / "grasp" / "grasp_trials.csv")
    plain = trials[trials.method.isin(["single", "ours"])]
    assert (plain.batches >= 1).all() and m["sim/fresh_batch_share_single"] == (trials[trials.method == "single"].batches > 1).mean()
    assert run.data.tags["git_commit"] not in ("", "unknown")
    hist = mlflow.MlflowClient().get_metric_history(mv.run_id, "train/bspn/loss_total") \
        or mlflow.MlflowClient().get_metric_history(mv.run_id, "train/bspn/total")
    assert len(hist) == 6  # one point per BSPN epoch
    arts = {a.path for a in mlflow.MlflowClient().list_artifacts(mv.run_id)}
    assert {"model", "report", "config", "dataset"} <= arts


def test_bench_times_the_registered_champion(toy_run, tmp_path):
    from bigrasp.bench import predict_models
    from bigrasp.model_set import ModelSet

    models, which = predict_models(tmp_path, {})
    assert isinstance(models, ModelSet) and which == f"champion, version {tracking.champion_version()}"


def test_second_run_trains_nothing_again(toy_run, isolated_home):
    cache = isolated_home / "outputs" / "cache"
    models = sorted(cache.glob("stages/*/*/*.pt"))
    assert {p.parent.parent.name for p in models} == {"sspn", "correction", "bspn", "bcpn"}
    before = {p: p.stat().st_mtime_ns for p in models}
    # an inference setting: the evaluation runs again, no network is trained (no grasps: they are
    # the grasp stage's own cache, checked by its tests)
    code, _, err = run_cli("run", *TOY, "data.name=toyrun", "inference.refine.max_iters=20", "grasp.enabled=false")
    assert code == 0, err[-2000:]
    assert {p: p.stat().st_mtime_ns for p in models} == before  # only the late stage re-ran


def test_the_ablations_full_variant_is_the_runs_model(toy_run, isolated_home):
    """One stage graph: `bigrasp ablate`'s full variant at the run's seed (0) is `bigrasp run`'s
    model, served from the same cache, with the same learning metrics to the last digit."""
    from bigrasp.flows.ablate import run_ablation
    from bigrasp.flows.config import compose

    version = next(l.split("version ", 1)[1].split()[0] for l in toy_run.splitlines() if l.startswith("model: "))
    tracking.configure()
    logged = mlflow.get_run(mlflow.MlflowClient().get_model_version("bigrasp", version).run_id).data.metrics
    cfg, yaml = compose([*TOY, "data.name=toyrun", "ablate.variants=[full]", "ablate.seeds=[0]",
                         "ablate.gallery_objects=1"])
    (full,) = run_ablation(cfg, yaml)["results"]
    assert full["computed"] == []                       # nothing trained or evaluated again
    assert "test/bcacr" in full["summary"] and "test/mug/bcacr" in full["per_category"]
    for key, value in {**full["summary"], **full["per_category"]}.items():
        assert logged[key] == value, key


def test_predict_writes_the_contract_and_reports_bad_inputs(toy_run, isolated_home, ycb_dir, tmp_path):
    mug = tmp_path / "mug_mm.obj"
    # the scanned mug in millimetres and y up: the output must come back in that frame
    import trimesh

    m = trimesh.load(ycb_dir / "ycb_025_mug.obj", force="mesh", process=False)
    v = m.vertices @ np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]]).T * 1000.0  # z-up m -> y-up mm
    trimesh.Trimesh(v, m.faces, process=False).export(mug)
    bad = tmp_path / "broken.stl"
    bad.write_text("solid nothing\nendsolid\n")
    out = tmp_path / "pred"
    code, stdout, err = run_cli("predict", str(mug), str(bad), str(tmp_path / "missing.ply"), "--out", str(out),
                                "--up", "y", "--set", "data.n_points=256")
    assert code == 1
    lines = [l for l in err.strip().splitlines() if l.startswith("error: ")]
    assert len(lines) == 2 and any(str(bad) in l for l in lines) and any("missing.ply" in l for l in lines)
    assert stdout.splitlines() == [f"wrote {out / 'mug_mm' / 'contacts.json'}"]   # the good mesh, as it finished
    c = json.loads((out / "mug_mm" / "contacts.json").read_text())
    for key in ("mesh", "units", "n_points", "left", "right", "balance_distance", "balance_distance_pair",
                "balanced", "refinement_iterations"):
        assert key in c
    assert c["units"] == "mm" and c["n_points"] == 256
    pts = np.array(c["left"]["points"] + c["right"]["points"])
    lo, hi = v.min(0), v.max(0)
    assert (pts >= lo - 1.0).all() and (pts <= hi + 1.0).all()  # in the input's mm, y-up frame
    with np.load(out / "mug_mm" / "saliency.npz") as z:
        assert z["b_refined"].shape == (256,)
        # the normals come back in the input's y-up frame with the points: the base's face down -y
        base = z["points"][:, 1] < z["points"][:, 1].min() + 0.5
        assert base.any() and np.median(z["normals"][base, 1]) < -0.5
    assert (out / "mug_mm" / "maps.png").is_file()


def test_predict_without_a_model_is_one_clear_line(prefect_harness, tmp_path, monkeypatch, ycb_dir):
    monkeypatch.setenv("MLFLOW_TRACKING_URI", f"sqlite:///{tmp_path / 'empty.db'}")
    code, _, err = run_cli("predict", str(ycb_dir / "ycb_025_mug.obj"), "--out", str(tmp_path / "o"))
    assert code == 1
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: model: ") and "bigrasp run" in lines[0]
