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
