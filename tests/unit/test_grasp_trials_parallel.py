"""The grasp stage's trials side by side: order kept, torch on one thread inside, restored after."""
import threading
import time

import torch

import pytest

from bigrasp.tasks import grasping as G


@pytest.fixture(autouse=True)
def _keep_thread_count(monkeypatch):
    monkeypatch.setattr(G, "trial_inputs", lambda root, oid, method, maps_dir: f"{oid}/{method}")
    before = torch.get_num_threads()
    yield
    torch.set_num_threads(before)


def test_parallel_trials_keep_their_order_and_restore_the_thread_count(monkeypatch, tmp_path):
    seen, started = [], []

    def fake_trial(cache, *, root, stamp, object_id, method, maps_dir, grasp):
        started.append((object_id, method))
        seen.append((threading.get_ident(), torch.get_num_threads()))
        time.sleep(0.05 if object_id == "a" else 0.0)      # the first finishes last
        return {"object": object_id, "method": method}

    monkeypatch.setattr(G, "grasp_trial_task", fake_trial)
    torch.set_num_threads(2)
    trials = [("a", "single"), ("a", "ours"), ("b", "single"), ("b", "ours")]
    rows = G.grasp_trials(str(tmp_path), trials, root="r", maps_dir="m", grasp={}, workers=2)
    assert [(r["object"], r["method"]) for r in rows] == trials
    # the two taken first are different objects' (spread_by_object), never one object's two methods
    assert set(started[:2]) == {("a", "single"), ("b", "single")}
    assert {n for _, n in seen} == {1}                     # torch on one thread in every trial
    assert len({t for t, _ in seen}) == 2                  # two threads did the work
    assert torch.get_num_threads() == 2
    assert (tmp_path / "grasp-trial" / "_hands" / "right_hand.urdf").is_file()


def test_one_worker_runs_in_this_thread_with_the_thread_count_untouched(monkeypatch, tmp_path):
    seen = []
    monkeypatch.setattr(G, "grasp_trial_task", lambda cache, **kw: seen.append(
        (threading.get_ident(), torch.get_num_threads())) or {"object": kw["object_id"], "method": kw["method"]})
    torch.set_num_threads(2)
    rows = G.grasp_trials(str(tmp_path), [("a", "ours"), ("b", "ours")], root="r", maps_dir="m",
                          grasp={}, workers=1)
    assert [r["object"] for r in rows] == ["a", "b"]
    assert seen == [(threading.get_ident(), 2)] * 2


def test_each_finished_trial_logs_its_outcome_and_the_running_tally(monkeypatch, tmp_path, caplog):
    outcomes = {("a", "ours"): dict(success=True, lift_height=0.151, tilt_deg=12.24, dropped=False, opt_s=4.0,
                                    sim_s=1.2, verify_tried=2, verify_passed=True, verify_s=8.1),
                ("b", "ours"): dict(success=False, lift_height=0.004, tilt_deg=50.8, dropped=True, opt_s=5.0,
                                    sim_s=1.0),
                ("b", "single"): dict(opt_s=2.0)}        # optimised only

    def fake_trial(cache, *, object_id, method, **kw):
        return {"object": object_id, "method": method, **outcomes[(object_id, method)]}

    monkeypatch.setattr(G, "grasp_trial_task", fake_trial)
    with caplog.at_level("INFO", logger=G.__name__):
        G.grasp_trials(str(tmp_path), list(outcomes), root="r", maps_dir="m", grasp={}, workers=1)
    lines = [r.getMessage() for r in caplog.records if r.name == G.__name__]
    assert lines == [
        "grasp 1/3: ours a lifted: rose 15.1 cm, tilt 12.2°; check passed in 2 pairing(s) (13 s); ours 1/1 lifted so far",
        "grasp 2/3: ours b failed: rose 0.4 cm, tilt 50.8°, dropped (6 s); ours 1/2 lifted so far",
        "grasp 3/3: single b optimised (2 s)"]


def _where_and_threads(tag):
    import os
    return tag, os.getpid(), torch.get_num_threads()


def _refuse(name):
    from bigrasp.errors import InputError
    raise InputError(name, "is not a mesh")


def test_with_workers_each_trial_runs_in_a_worker_process_on_one_torch_thread(monkeypatch, tmp_path):
    """The trials' library call goes to spawned processes (PyBullet holds Python's lock while it
    steps, so threads would take turns), torch on one thread there; an input error raised in a
    worker comes back whole, its input and reason kept, the rows in order."""
    import os

    from bigrasp.errors import InputError

    def fake_trial(cache, *, root, stamp, object_id, method, maps_dir, grasp):
        if object_id == "broken":
            return G.in_trial_process(_refuse, "broken.obj")
        tag, pid, threads = G.in_trial_process(_where_and_threads, f"{object_id}/{method}")
        return {"object": object_id, "method": method, "tag": tag, "pid": pid, "threads": threads}

    monkeypatch.setattr(G, "grasp_trial_task", fake_trial)
    torch.set_num_threads(2)
    trials = [("a", "single"), ("a", "ours"), ("b", "single"), ("b", "ours")]
    rows = G.grasp_trials(str(tmp_path), trials, root="r", maps_dir="m", grasp={}, workers=2)
    assert [r["tag"] for r in rows] == ["a/single", "a/ours", "b/single", "b/ours"]
    assert all(r["pid"] != os.getpid() for r in rows) and {r["threads"] for r in rows} == {1}
    assert torch.get_num_threads() == 2
    assert G._TRIAL_POOL.get() is None                     # no pool left behind for later calls
    with pytest.raises(InputError) as err:
        G.grasp_trials(str(tmp_path), [("a", "ours"), ("broken", "ours")], root="r", maps_dir="m",
                       grasp={}, workers=2)
    assert (err.value.source, err.value.reason) == ("broken.obj", "is not a mesh")
    assert str(err.value) == "broken.obj: is not a mesh"


def test_without_a_pool_the_library_call_runs_in_the_calling_process():
    import os
    assert G.in_trial_process(_where_and_threads, "x")[:2] == ("x", os.getpid())


def test_side_by_side_workers_take_each_objects_first_trial_before_any_second():
    """An object's first trial builds its collision shape under a lock: the trials next to each
    other in the workers' queue are different objects' wherever there are two."""
    trials = [("a", "single"), ("a", "ours"), ("b", "single"), ("b", "ours"), ("c", "single")]
    assert G.spread_by_object(trials) == [0, 2, 4, 1, 3]
    assert G.spread_by_object([("a", "ours"), ("b", "ours")]) == [0, 1]      # one method: as given
    assert G.spread_by_object([("a", "single"), ("a", "ours"), ("a", "single_checked")]) == [0, 1, 2]
    assert G.spread_by_object([]) == []
