"""`bigrasp bench` (bigrasp.bench): report shape, target logic, option handling, and that the
measured figures are real positive numbers (timings themselves are never asserted)."""
import json
import math

import numpy as np
import pytest
import torch

from bigrasp import bench
from bigrasp.bench import (SECTIONS, TARGETS, VALUE_KEYS, BenchConfig, bspn_train_step_fn,
                           evaluate_targets, run_bench, selected_sections,
                           synthetic_bimanual_object)
from bigrasp.errors import InputError



@pytest.fixture(autouse=True)
def one_thread():
    """Tiny tensors on a shared 2-core machine run many times faster on one torch thread."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


TINY = {"n_points": 200, "matmul_n": 128, "repeats": 1, "warmup": 0}


def _positive(v) -> bool:
    return isinstance(v, float) and math.isfinite(v) and v > 0


def test_targets_met_by_comparison_and_missing_values_not_met():
    t = evaluate_targets({"sspn_map_s": 1.5, "predict_s": 3.01, "bspn_train_efficiency": 0.5,
                          "predict_peak_mib": float("nan"), "grasp_opt_hand_s": None})
    assert set(t) == set(TARGETS)
    assert t["sspn_map_s"] == {"target": 1.5, "comparison": "<=", "value": 1.5, "met": True}
    assert t["predict_s"]["met"] is False                       # 3.01 > 3
    assert t["bspn_train_efficiency"]["met"] is True            # >= 0.5 at the boundary
    assert evaluate_targets({"bspn_train_efficiency": 0.49})["bspn_train_efficiency"]["met"] is False
    assert t["predict_peak_mib"]["met"] is False                # NaN is not a measurement
    assert t["grasp_opt_hand_s"]["met"] is False and t["sim_lift_s"]["value"] is None


def test_tiny_run_reports_every_key_and_is_json():
    r = run_bench({"bench": {**TINY, "only": ["matmul", "sspn_map"]}})
    assert set(VALUE_KEYS) <= set(r) and {"targets", "machine", "notes", "errors"} <= set(r)
    assert _positive(r["matmul_gflops"]) and _positive(r["sspn_map_s"])
    for key in ("bspn_train_step_s", "predict_s", "grasp_opt_hand_s", "sim_lift_s"):
        assert r[key] is None
    assert r["errors"] == []
    assert r["skipped"] == [s for s in SECTIONS if s not in ("matmul", "sspn_map")]
    assert r["targets"]["sspn_map_s"]["value"] == r["sspn_map_s"]
    assert r["targets"]["sspn_map_s"]["met"] == (r["sspn_map_s"] <= 1.5)
    assert "ablate_dask_speedup" not in r                         # no key that is always empty
    assert r["machine"]["cpu_count"] >= 1 and r["machine"]["torch_threads"] >= 1
    assert json.loads(json.dumps(r)) == r                       # plain JSON types throughout


def test_predict_section_runs_the_whole_pipeline(tmp_path):
    store = {"uri": f"sqlite:///{tmp_path / 'mlflow.db'}"}          # no champion registered there
    r = run_bench({"bench": {**TINY, "n_points": 300, "only": ["predict"]}, "tracking": store})
    assert r["errors"] == []
    assert r["predict_model"].startswith("untrained")
    assert _positive(r["predict_s"]) and _positive(r["predict_peak_mib"])
    st = r["predict_stages"]
    assert {"load_repair_sample", "frame", "sspn", "bspn_bcpn", "contacts"} <= set(st)
    assert st["refinement_ran"] or "refine_substitute" in st    # a refinement is always timed
    json.dumps(r)


def test_bspn_efficiency_is_flops_over_step_time_over_matmul():
    r = run_bench({"bench": {**TINY, "n_points": 64, "batch_size": 2, "only": ["bspn_train"]}})
    from bigrasp.nets.bspn import bspn_flops_per_step
    assert r["errors"] == [] and _positive(r["bspn_train_step_s"])
    expected = bspn_flops_per_step(64, 2) / r["bspn_train_step_s"] / 1e9 / r["matmul_gflops"]
    assert r["bspn_train_efficiency"] == pytest.approx(expected)
    assert "bspn_train_gflops" not in r


def test_failing_section_reports_null_and_an_error(monkeypatch):
    def boom(cfg, fx):
        raise RuntimeError("no SSPN today")
    monkeypatch.setitem(bench.BENCHES, "sspn_map", boom)
    r = run_bench({"bench": {**TINY, "only": ["sspn_map"]}})
    assert r["sspn_map_s"] is None and r["targets"]["sspn_map_s"]["met"] is False
    assert r["errors"] == [{"source": "sspn_map", "reason": "RuntimeError: no SSPN today"}]


def test_options_are_validated():
    with pytest.raises(InputError, match="bench.only"):
        run_bench({"bench": {"only": ["warp_drive"]}})
    with pytest.raises(InputError, match="bench.repeat"):
        run_bench({"bench": {"repeat": 3}})
    assert selected_sections(BenchConfig(only=("bspn_train",))) == ["matmul", "bspn_train"]
    assert selected_sections(BenchConfig()) == list(SECTIONS)


def test_synthetic_objects_have_both_hands_in_the_normalised_frame():
    pts, lab = synthetic_bimanual_object(3, 1000)
    assert pts.shape == (1000, 3) and lab.shape == (1000,)
    assert np.linalg.norm(pts, axis=1).max() == pytest.approx(1.0, abs=1e-5)
    assert (lab == 1).sum() == 100 and (lab == 2).sum() > 20
    assert set(np.unique(lab)) == {0, 1, 2}


def test_bspn_training_step_learns():
    step = bspn_train_step_fn(BenchConfig(n_points=64, batch_size=2))
    losses = [step() for _ in range(8)]
    assert all(math.isfinite(x) for x in losses) and losses[-1] < losses[0]


@pytest.mark.slow
def test_grasp_and_lift_sections():
    r = run_bench({"bench": {**TINY, "only": ["grasp_opt_hand", "grasp_opt_bimanual", "sim_lift"]}})
    assert r["errors"] == []
    for key in ("grasp_opt_hand_s", "grasp_opt_hand_first_batch_s", "grasp_opt_bimanual_s", "sim_lift_s",
                "sim_lift_cold_s"):
        assert _positive(r[key])


def test_the_bench_group_composes_and_matches_its_dataclass():
    """`bigrasp bench bench.only=[…]` (as the README says) needs a `bench` group in conf/."""
    from dataclasses import fields

    from bigrasp.flows.config import compose
    cfg, _ = compose(["bench.only=[sspn_map,predict]"])
    assert cfg["bench"]["only"] == ["sspn_map", "predict"]
    assert set(cfg["bench"]) == {f.name for f in fields(BenchConfig)}
