"""bigrasp.experiments.stage_cache: a stage runs once per key, also across concurrent processes."""
from __future__ import annotations

import multiprocessing as mp
import time
from pathlib import Path

from bigrasp.experiments.stage_cache import StageCache, stage_key


def _slow_stage(cache_dir: str, log: str) -> dict:
    def fn(work: Path) -> dict:
        with open(log, "a") as fh:
            fh.write("ran\n")
        time.sleep(0.5)  # long enough for the other process to arrive while this one holds the lock
        (work / "model.pt").write_text("weights")
        return {"model": str(work / "model.pt")}

    return StageCache(cache_dir, code="fixed").run("sspn", [{"epochs": 3}], fn)[1]


def test_a_stage_runs_once_per_key_and_keys_follow_the_config(tmp_path):
    calls = []
    cache = StageCache(tmp_path, code="v1")
    fn = lambda w: calls.append(w) or {"n": len(calls)}  # noqa: E731
    k1, a = cache.run("bspn", [{"use_lp": True}], fn)
    k2, b = cache.run("bspn", [{"use_lp": True}], fn)
    k3, c = cache.run("bspn", [{"use_lp": False}], fn)
    assert (k1, a) == (k2, b) and a == {"n": 1} and c == {"n": 2} and k3 != k1
    assert cache.computed == ["bspn", "bspn"]
    assert StageCache(tmp_path, code="v2").run("bspn", [{"use_lp": True}], fn)[1] == {"n": 3}  # new code: rerun
    assert stage_key("s", {"a": 1, "b": 2}) == stage_key("s", {"b": 2, "a": 1})
    assert (tmp_path / "bspn" / k1 / "result.json").is_file()


def test_concurrent_processes_compute_a_shared_stage_once(tmp_path):
    log = tmp_path / "log.txt"
    ctx = mp.get_context("fork")  # Linux; the stage function touches no torch state
    with ctx.Pool(2) as pool:
        outs = pool.starmap(_slow_stage, [(str(tmp_path / "c"), str(log))] * 2)
    assert outs[0] == outs[1] and Path(outs[0]["model"]).read_text() == "weights"
    assert log.read_text() == "ran\n"


def test_training_keys_follow_the_torch_thread_count(tmp_path):
    """The thread count changes trained weights (reduction order), so it is part of the keys of
    the experiments' training stages and of the pipeline's artifact-task folders."""
    import torch

    from bigrasp.experiments.stage_cache import numeric_env
    from bigrasp.tasks.caching import work_folder

    before = torch.get_num_threads()
    try:
        torch.set_num_threads(1)
        env1, folder1 = numeric_env(), work_folder(str(tmp_path), "train-bspn", "code", {"epochs": 3})
        torch.set_num_threads(2)
        env2, folder2 = numeric_env(), work_folder(str(tmp_path), "train-bspn", "code", {"epochs": 3})
    finally:
        torch.set_num_threads(before)
    assert env1 == {"torch_threads": 1} and env2 == {"torch_threads": 2}
    assert folder1 != folder2 and folder1.parent == folder2.parent == tmp_path / "train-bspn"


def test_the_experiments_training_stages_key_on_the_thread_count_and_device(monkeypatch):
    from bigrasp.experiments import core

    class _Stop(Exception):
        pass

    class _Cache:
        def run(self, stage, parts, fn):
            self.stage, self.parts = stage, parts
            raise _Stop

    class _Dataset:
        def records_by_id(self, ids):
            return []

    monkeypatch.setattr(core, "load_dataset", lambda root: _Dataset())
    monkeypatch.setattr(core, "dataset_identity", lambda root, ids: ["data"])
    keys = []
    for device in ("cpu", "cuda"):
        cache = _Cache()
        try:
            core.train_models({"train": {"sspn": {"epochs": 1}}, "device": device}, "root", [], cache)
        except _Stop:
            pass
        assert cache.stage == "sspn" and {**core.numeric_env(), "device": device} in cache.parts
        keys.append(cache.parts)
    assert keys[0] != keys[1]          # a GPU-trained SSPN is never served to a CPU run
