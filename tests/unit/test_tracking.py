import time
from pathlib import Path

import pytest

from bigrasp import tracking


def test_uri_defaults_to_sqlite_under_home(isolated_home, monkeypatch):
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    uri = tracking.tracking_uri()
    assert uri == f"sqlite:///{isolated_home / 'mlruns' / 'mlflow.db'}"
    assert Path(uri[len("sqlite:///"):]).is_absolute()


def test_env_overrides(monkeypatch):
    monkeypatch.setenv("MLFLOW_TRACKING_URI", "http://127.0.0.1:5999")
    assert tracking.tracking_uri("sqlite:///x.db") == "http://127.0.0.1:5999"


def test_run_logs_config_commit_artifacts_and_registry(isolated_home, tmp_path, monkeypatch):
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    cfg = {"data": {"name": "t", "n_points": 10}, "seed": 3}
    with tracking.run("bigrasp-test", "unit", cfg, config_yaml="seed: 3\n") as run_id:
        tracking.log_metrics(run_id, {"test/bcacr": 0.5, "nan": float("nan")}, step=2)
        model = tmp_path / "model"
        model.mkdir()
        (model / "w.pt").write_bytes(b"123")
        tracking.log_artifact(run_id, model, "model")
    import mlflow

    r = mlflow.get_run(run_id)
    assert r.data.params["data.n_points"] == "10" and r.data.metrics == {"test/bcacr": 0.5}
    assert r.data.tags["git_commit"]
    assert r.info.artifact_uri.startswith((isolated_home / "mlruns" / "artifacts").as_uri())
    version = tracking.register_model_set(run_id)
    assert tracking.champion_version() == version
    assert tracking.version_run_id(version) == run_id
    local = tracking.download_model_set(None, tmp_path / "dl")
    assert (local / "w.pt").read_bytes() == b"123"
    with pytest.raises(LookupError):
        tracking.download_model_set("no-such-alias")
    import shutil                                          # the champion's files deleted by hand:
    shutil.rmtree(isolated_home / "mlruns" / "artifacts")  # a clear LookupError, not MLflow's own
    with pytest.raises(LookupError, match="artifacts .* cannot be read"):
        tracking.download_model_set(None, tmp_path / "dl2")


def test_last_tagged_run_is_the_newest_finished_one(isolated_home, monkeypatch):
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    assert tracking.last_tagged_run("bigrasp-none", "data_fingerprint") is None
    ids = []
    for fp in ("aaa", "bbb"):
        with tracking.run("bigrasp-tagged", fp, {"seed": 0}) as run_id:
            tracking.set_tags(run_id, {"data_fingerprint": fp})
            ids.append(run_id)
        time.sleep(0.01)                      # distinct start times (ms resolution)
    with tracking.run("bigrasp-tagged", "untagged", {"seed": 0}):
        pass
    failed = tracking.start_run("bigrasp-tagged", "failed", {"seed": 0})
    tracking.set_tags(failed, {"data_fingerprint": "ccc"})
    tracking.end_run(failed, "FAILED")
    assert tracking.last_tagged_run("bigrasp-tagged", "data_fingerprint") == {"run_id": ids[1], "fingerprint": "bbb"}


def _dead_pid() -> int:
    import subprocess
    import sys

    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid                        # reaped: no process has this pid now (until it is reused)


def test_runs_of_dead_processes_are_ended_and_the_others_left_running(tmp_path, monkeypatch):
    """A command killed outright (SIGKILL) cannot end its MLflow run; the next top-level run against
    the same store ends it as KILLED, and only runs of this host whose process is gone."""
    from mlflow.tracking import MlflowClient

    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    dead = tracking.start_run("bigrasp-reap", "killed", {}, uri=uri)
    mine = tracking.start_run("bigrasp-reap", "alive", {}, uri=uri)
    elsewhere = tracking.start_run("bigrasp-reap", "other-host", {}, uri=uri)
    client = MlflowClient()
    assert client.get_run(dead).data.tags["bigrasp.pid"] == str(__import__("os").getpid())
    client.set_tag(dead, "bigrasp.pid", str(_dead_pid()))
    client.set_tag(elsewhere, "bigrasp.pid", str(_dead_pid()))
    client.set_tag(elsewhere, "bigrasp.host", "another-machine")
    tracking._OPEN.pop(dead)                      # as if that process had died with it
    fresh = tracking.start_run("bigrasp-reap", "next command", {}, uri=uri)   # reaps first
    status = {r: client.get_run(r).info.status for r in (dead, mine, elsewhere, fresh)}
    assert status == {dead: "KILLED", mine: "RUNNING", elsewhere: "RUNNING", fresh: "RUNNING"}
    # a command stopped by a signal ends what it opened itself
    assert sorted(tracking.end_open_runs("KILLED")) == sorted([mine, elsewhere, fresh])
    assert {client.get_run(r).info.status for r in (mine, elsewhere, fresh)} == {"KILLED"}
    assert tracking.end_open_runs() == []


def test_a_new_store_is_created_by_one_process_at_a_time(tmp_path, monkeypatch):
    """Two commands started at once in a fresh home must not migrate one SQLite file together: a
    command opening a new store waits for the lock beside it, then finds the tables made."""
    import sqlite3
    import threading

    from bigrasp.file_lock import locked

    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    db = tmp_path / "mlruns" / "mlflow.db"
    uri = f"sqlite:///{db}"
    done = threading.Event()
    with locked(str(db) + ".lock"):                   # another command is creating the store
        worker = threading.Thread(target=lambda: (tracking.configure(uri), done.set()), daemon=True)
        worker.start()
        time.sleep(1.0)
        assert not done.is_set() and not db.exists()   # ... so this one waits, touching nothing
    worker.join(timeout=120)
    assert done.is_set()
    with sqlite3.connect(db) as con:
        tables = {r[0] for r in con.execute("select name from sqlite_master where type='table'")}
    assert {"experiments", "runs", "registered_models", "alembic_version"} <= tables
    tracking.configure(uri)                            # once made, a second call returns at once
