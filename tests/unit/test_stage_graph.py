"""bigrasp.experiments.core: the one stage graph every command trains and evaluates with.

The stage functions are replaced by recorders here (training is exercised by the trainers' own
tests and the flow tests): what is checked is the graph's order, its hooks, its cache and the
rule for an object whose prediction fails."""
from __future__ import annotations

import json
from types import SimpleNamespace

import pytest

from bigrasp.errors import InputError
from bigrasp.experiments import core
from bigrasp.experiments.stage_cache import StageCache

CFG = {"train": {"sspn": {"epochs": 3}, "correction": {"epochs": 2}, "bspn": {"epochs": 5}, "bcpn": {"epochs": 4}},
       "inference": {"tau_c": 0.7}, "device": "cpu"}


@pytest.fixture
def fake_stages(monkeypatch, tmp_path):
    calls: list[str] = []

    def trainer(name):
        def fn(work, recs, cfg, *args, on_epoch=None, on_update=None, device="cpu"):
            calls.append(name)
            if on_epoch:
                for e in range(int(cfg["epochs"])):
                    on_epoch(e, {"loss": 1.0 / (e + 1)})
            (work / f"{name}.pt").write_text(name)
            return {"model": str(work / f"{name}.pt"), "history": str(work / "history.json")}
        return fn

    def mapper(name):
        def fn(work, recs, *args, device="cpu"):
            calls.append(name)
            return {"maps": str(work / f"{name}.npz")}
        return fn

    class _ModelSet:
        def save(self, path):
            path.mkdir(parents=True, exist_ok=True)
            return path

    S = core.S
    for name, fn in {"sspn_stage": trainer("sspn"), "correction_stage": trainer("correction"),
                     "bspn_stage": trainer("bspn"), "bcpn_stage": trainer("bcpn"),
                     "sspn_maps_stage": mapper("sspn-maps"), "correction_maps_stage": mapper("correction-maps"),
                     "bspn_maps_stage": mapper("bspn-maps")}.items():
        monkeypatch.setattr(S, name, fn)
    monkeypatch.setattr(S, "build_model_set", lambda *a: calls.append("model-set") or _ModelSet())
    records = [SimpleNamespace(id=i, category="mug") for i in ("a", "b", "c")]
    monkeypatch.setattr(core, "load_dataset",
                        lambda root: SimpleNamespace(records_by_id=lambda ids: [r for r in records if r.id in ids]))
    monkeypatch.setattr(core, "records_fingerprint", lambda root, ids: "+".join(sorted(ids)))   # no files here
    return calls


def test_the_graph_runs_every_learning_stage_in_order_once_through_the_hooks(fake_stages, tmp_path):
    seen, epochs = [], {}
    hooks = core.StageHooks(run=lambda stage, compute: seen.append(stage) or compute(),
                            epochs=lambda stage, total: (lambda e, m: epochs.setdefault(stage, []).append((e, total))))
    cache = StageCache(tmp_path / "cache", code="fixed")
    first = core.train_models(CFG, "root", ["a", "b"], cache, hooks)
    assert seen == list(core.LEARNING_STAGES) and fake_stages == list(core.LEARNING_STAGES)
    assert {s: len(v) for s, v in epochs.items()} == {"sspn": 3, "correction": 2, "bspn": 5, "bcpn": 4}
    assert epochs["bspn"][-1] == (4, 5)
    again = StageCache(tmp_path / "cache", code="fixed")
    assert core.train_models(CFG, "root", ["a", "b"], again) == first and again.computed == []
    # a test-time setting changes only the model set: the networks are shared
    other = StageCache(tmp_path / "cache", code="fixed")
    core.train_models({**CFG, "inference": {"tau_c": 0.5}}, "root", ["a", "b"], other)
    assert other.computed == ["model-set"]


def test_a_failed_object_is_a_named_zero_row_counted_in_the_summary(fake_stages, monkeypatch, tmp_path):
    def evaluate_records(models, recs, **kw):
        (rec,) = recs
        if rec.id == "b":
            raise InputError(rec.id, "the model labels no point for the left hand")
        return [{"object_id": rec.id, "category": rec.category, "bcacr": 1.0, "precision": 1.0, "recall": 1.0,
                 "iou": 1.0}]

    monkeypatch.setattr(core, "evaluate_records", evaluate_records)
    monkeypatch.setattr(core.ModelSet, "load", staticmethod(lambda d: object()))
    failed, progress = [], []
    hooks = core.StageHooks(failed=lambda oid, msg: failed.append((oid, msg)),
                            progress=lambda k, n, oid: progress.append((k, n, oid)))
    cache = StageCache(tmp_path / "cache", code="fixed")
    ev = core.evaluate_models("model", "key", CFG, "root", ["a", "b", "c"], cache, hooks)
    assert [r["object_id"] for r in ev["rows"]] == ["a", "b", "c"]
    bad = ev["rows"][1]
    assert bad["failed"] == 1.0 and bad["bcacr"] == 0.0 and "left hand" in bad["error"]
    assert failed == [("b", bad["error"])] and progress == [(1, 3, "a"), (2, 3, "b"), (3, 3, "c")]
    assert ev["summary"]["test/failed"] == pytest.approx(1 / 3)
    assert ev["summary"]["test/bcacr"] == pytest.approx(2 / 3)
    # served from the cache, the failure is still reported
    failed.clear()
    again = core.evaluate_models("model", "key", CFG, "root", ["a", "b", "c"], StageCache(tmp_path / "cache", code="fixed"),
                                 hooks)
    assert failed == [("b", bad["error"])] and again["summary"] == ev["summary"]
    assert json.loads((tmp_path / "cache" / "evaluate").glob("*/result.json").__next__().read_text())["rows"][1]["failed"] == 1.0
