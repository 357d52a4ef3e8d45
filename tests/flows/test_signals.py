"""Commands stopped the ways machines stop them: SIGTERM to the process group (a job scheduler),
SIGKILL (the OOM killer, a lost node), SIGTERM to a server command. Each test runs the installed
`bigrasp` command as a process of its own, in a project home of its own."""
from __future__ import annotations

import os
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from .toy import TOY

BIGRASP = str(Path(sys.executable).with_name("bigrasp"))
pytestmark = pytest.mark.slow        # each starts `bigrasp` processes of its own: minutes (pytest -m slow)


def _env(home: Path) -> dict:
    env = {**os.environ, "BIGRASP_HOME": str(home), "PREFECT_SERVER_ANALYTICS_ENABLED": "false",
           "DO_NOT_TRACK": "1", "PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS": "90"}
    for own in ("MLFLOW_TRACKING_URI", "PREFECT_API_URL", "PREFECT_SERVER_DATABASE_CONNECTION_URL"):
        env.pop(own, None)                 # this test process's, not the command's
    return env


def _start(home: Path, *argv: str) -> tuple[subprocess.Popen, Path]:
    home.mkdir(parents=True, exist_ok=True)
    err = home / f"stderr-{time.monotonic_ns()}.txt"
    proc = subprocess.Popen([BIGRASP, *argv], cwd=home, env=_env(home), stdout=subprocess.PIPE,
                            stderr=err.open("w"), text=True, start_new_session=True)
    return proc, err


def _wait_for(proc: subprocess.Popen, err: Path, marker: str, timeout: float = 600, poll_s: float = 0.5) -> None:
    end = time.monotonic() + timeout
    while marker not in err.read_text():
        assert proc.poll() is None, f"exited ({proc.returncode}) before {marker!r}: {err.read_text()[-2000:]}"
        assert time.monotonic() < end, f"no {marker!r} within {timeout} s"
        time.sleep(poll_s)


def _runs(home: Path) -> list[tuple[str, str]]:
    with sqlite3.connect(home / "mlruns" / "mlflow.db") as db:
        return db.execute("select name, status from runs order by start_time").fetchall()


def _metrics(home: Path, run_name: str = "run") -> dict[str, float]:
    """The logged metrics of the newest FINISHED run named ``run_name``."""
    with sqlite3.connect(home / "mlruns" / "mlflow.db") as db:
        (run_id,) = db.execute("select run_uuid from runs where name = ? and status = 'FINISHED' "
                               "order by start_time desc limit 1", (run_name,)).fetchone()
        rows = db.execute("select key, value from latest_metrics where run_uuid = ?", (run_id,)).fetchall()
    return dict(rows)


def test_sigterm_to_the_process_group_stops_a_run_promptly(tmp_path):
    """As a job scheduler stops work: the whole group (the ephemeral Prefect server too) gets
    SIGTERM during BSPN. The command stops within a minute, says what is kept in one line, prints
    no traceback, and leaves no MLflow run RUNNING."""
    home = tmp_path / "home"
    proc, err = _start(home, "run", *TOY, "data.name=sigterm")
    _wait_for(proc, err, "bspn epoch")
    t0 = time.monotonic()
    os.killpg(proc.pid, signal.SIGTERM)
    proc.communicate(timeout=120)
    took, text = time.monotonic() - t0, err.read_text()
    assert proc.returncode == 143, text[-2000:]
    assert took < 60, f"stopped after {took:.0f} s"
    assert "stopped: completed stages are kept" in text and "Traceback" not in text
    assert _runs(home) and all(status != "RUNNING" for _, status in _runs(home))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _listening(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


def _group(pgid: int) -> set[str]:
    return set(subprocess.run(["pgrep", "-g", str(pgid)], capture_output=True, text=True).stdout.split())


def test_sigterm_stops_the_ui_and_every_process_it_started(tmp_path):
    """`bigrasp ui` runs `mlflow ui`, which forks uvicorn workers; SIGTERM to the command (the pid a
    service manager knows) stops them all and frees the port."""
    port = _free_port()
    proc, err = _start(tmp_path / "home", "ui", "--port", str(port))
    server: set[str] = set()
    try:
        end = time.monotonic() + 120
        while not _listening(port):
            assert proc.poll() is None, err.read_text()[-2000:]
            assert time.monotonic() < end, "the UI never listened"
            time.sleep(0.5)
        (child,) = subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True, text=True).stdout.split()
        server = _group(int(child))                # mlflow ui and its workers: a process group of their own
        assert child in server and len(server) >= 2
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=30)
        time.sleep(1)
        assert not _listening(port)
        assert not _group(int(child)), f"left running: {_group(int(child))}"
        assert "Traceback" not in err.read_text()
    finally:
        for pid in server | {str(proc.pid)}:       # whatever a failure left behind
            try:
                os.kill(int(pid), signal.SIGKILL)
            except ProcessLookupError:
                pass


def test_a_run_killed_in_bspn_bcpn_and_the_grasp_stage_resumes_to_the_same_metrics(tmp_path):
    """SIGKILL (nothing runs on the way out) to the whole group, three times: during BSPN, during
    BCPN and during the grasp stage, each time on the run that resumed the last. The fourth run
    completes with the metrics of a run never interrupted, and no MLflow run is left RUNNING."""
    ref_home, home = tmp_path / "reference", tmp_path / "killed"
    # the toy's BSPN and BCPN take a fraction of a second: here they get enough epochs (a few
    # seconds each, checkpoints every 10) that the kill lands inside the stage it is meant for
    args = ("run", *TOY, "data.name=killed", "train.bspn.epochs=120", "train.bspn.M=10", "train.bcpn.epochs=80")
    ref, ref_err = _start(ref_home, *args)
    assert ref.wait(timeout=1200) == 0, ref_err.read_text()[-2000:]
    for marker, stage_done in (("bspn epoch 1/", "bspn epoch 120/"), ("bcpn epoch 1/", "bcpn epoch 80/"),
                               ("grasp 1/", "grasp 6/")):
        proc, err = _start(home, *args)
        _wait_for(proc, err, marker, timeout=1200, poll_s=0.1)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=60)
        assert stage_done not in err.read_text(), f"the kill meant for {marker!r} landed after {stage_done!r}"
    proc, err = _start(home, *args)
    assert proc.wait(timeout=1200) == 0, err.read_text()[-2000:]
    assert all(status != "RUNNING" for _, status in _runs(home))
    assert [s for _, s in _runs(home)].count("KILLED") == 3
    expected, got = _metrics(ref_home), _metrics(home)
    keys = [k for k in expected if k.startswith(("test/", "sim/success_rate")) and not k.endswith("_s")]  # not times
    assert keys and {k: got[k] for k in keys} == {k: expected[k] for k in keys}
