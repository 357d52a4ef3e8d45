"""The grasp stage's trials side by side: order kept, torch on one thread inside, restored after."""
import threading
import time

import torch

import pytest

from tasks import grasping as G


@pytest.fixture(autouse=True)
def _keep_thread_count():
    before = torch.get_num_threads()
    yield
    torch.set_num_threads(before)


def test_parallel_trials_keep_their_order_and_restore_the_thread_count(monkeypatch, tmp_path):
    seen = []

    def fake_trial(cache, *, root, stamp, object_id, method, maps_dir, grasp):
        seen.append((threading.get_ident(), torch.get_num_threads()))
        time.sleep(0.05 if object_id == "a" else 0.0)      # the first finishes last
        return {"object": object_id, "method": method}

    monkeypatch.setattr(G, "grasp_trial_task", fake_trial)
    torch.set_num_threads(2)
    trials = [("a", "single"), ("a", "ours"), ("b", "single"), ("b", "ours")]
    rows = G.grasp_trials(str(tmp_path), trials, root="r", stamp="s", maps_dir="m", grasp={}, workers=2)
    assert [(r["object"], r["method"]) for r in rows] == trials
    assert {n for _, n in seen} == {1}                     # torch on one thread in every trial
    assert len({t for t, _ in seen}) == 2                  # two threads did the work
    assert torch.get_num_threads() == 2
    assert (tmp_path / "grasp-trial" / "_hands" / "right_hand.urdf").is_file()


def test_one_worker_runs_in_this_thread_with_the_thread_count_untouched(monkeypatch, tmp_path):
    seen = []
    monkeypatch.setattr(G, "grasp_trial_task", lambda cache, **kw: seen.append(
        (threading.get_ident(), torch.get_num_threads())) or kw["object_id"])
    torch.set_num_threads(2)
    assert G.grasp_trials(str(tmp_path), [("a", "ours"), ("b", "ours")], root="r", stamp="s", maps_dir="m",
                          grasp={}, workers=1) == ["a", "b"]
    assert seen == [(threading.get_ident(), 2)] * 2
