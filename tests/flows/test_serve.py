"""`bigrasp serve` against a real local Prefect server: the toy retrain flow served on a 5 s interval
completes a scheduled run. Both processes (server, server of the deployment) are ours and are
always terminated; everything binds to 127.0.0.1."""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from tests.flows.test_retrain import toy_overrides

REPO = Path(__file__).resolve().parents[2]
SERVE = """
import json, sys
from bigrasp.flows.config import compose
from bigrasp.flows.serve import serve_retrain
cfg, yaml = compose(json.loads(sys.argv[1]))
serve_retrain(cfg, yaml, interval=5, name=sys.argv[2])
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env(prefect_home: Path, api: str | None) -> dict:
    env = {**os.environ, "PREFECT_HOME": str(prefect_home), "PREFECT_SERVER_ANALYTICS_ENABLED": "false",
           "PREFECT_SERVER_UI_ENABLED": "false", "PREFECT_SERVER_SERVICES_SCHEDULER_LOOP_SECONDS": "2",
           "PREFECT_RUNNER_POLL_FREQUENCY": "2", "DO_NOT_TRACK": "1"}
    env.pop("PREFECT_API_URL", None)
    if api:
        env["PREFECT_API_URL"] = api
    return env


def _start(argv: list[str], env: dict, log: Path) -> subprocess.Popen:
    return subprocess.Popen(argv, env=env, cwd=REPO, stdout=log.open("w"), stderr=subprocess.STDOUT,
                            start_new_session=True)     # its own process group, ended as one


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)


def _wait_healthy(api: str, server: subprocess.Popen, timeout: float = 90) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert server.poll() is None, "prefect server exited"
        try:
            if httpx.get(f"{api}/health", timeout=2).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        time.sleep(1)
    raise AssertionError(f"prefect server not healthy after {timeout} s")


def _run_states(api: str, deployment: str) -> list[str]:
    from prefect.client.orchestration import get_client
    from prefect.client.schemas.filters import DeploymentFilter, DeploymentFilterName
    from prefect.settings import PREFECT_API_URL, temporary_settings

    with temporary_settings({PREFECT_API_URL: api}):
        with get_client(sync_client=True) as client:
            runs = client.read_flow_runs(deployment_filter=DeploymentFilter(
                name=DeploymentFilterName(any_=[deployment])))
    return [r.state.type.value for r in runs if r.state is not None]


def _wait_completed(api: str, deployment: str, serving: subprocess.Popen, log: Path,
                    timeout: float = 240) -> list[str]:
    deadline = time.monotonic() + timeout
    states: list[str] = []
    while time.monotonic() < deadline:
        assert serving.poll() is None, "serve exited:\n" + log.read_text()[-3000:]
        states = _run_states(api, deployment)
        if "COMPLETED" in states:
            return states
        assert not {"FAILED", "CRASHED"} & set(states), log.read_text()[-3000:]
        time.sleep(3)
    raise AssertionError(f"no completed run in {timeout} s (states {states}):\n" + log.read_text()[-3000:])


@pytest.mark.slow
@pytest.mark.timeout(420)
def test_served_retrain_completes_a_scheduled_run(isolated_home, tmp_path):
    port, home = _free_port(), tmp_path / "prefect-home"
    api = f"http://127.0.0.1:{port}/api"
    name = "bigrasp-retrain-test"
    server = _start([sys.executable, "-m", "prefect", "server", "start", "--host", "127.0.0.1",
                     "--port", str(port), "--no-ui", "--no-late-runs"], _env(home, None), tmp_path / "server.log")
    serving = None
    try:
        _wait_healthy(api, server)
        overrides = toy_overrides("serve-toy", tmp_path / "mlruns")
        serving = _start([sys.executable, "-c", SERVE, json.dumps(overrides), name], _env(home, api),
                         tmp_path / "serve.log")
        states = _wait_completed(api, name, serving, tmp_path / "serve.log")
        assert "COMPLETED" in states
    finally:
        if serving is not None:
            _stop(serving)
        _stop(server)
    assert server.poll() is not None and (serving is None or serving.poll() is not None)


def test_serve_without_a_server_is_one_line(monkeypatch):
    from bigrasp.errors import InputError
    from bigrasp.flows.serve import serve_retrain

    monkeypatch.setenv("PREFECT_API_URL", f"http://127.0.0.1:{_free_port()}/api")
    with pytest.raises(InputError, match="no Prefect server answers"):
        serve_retrain({}, "", cron="0 3 * * *")
    with pytest.raises(InputError, match="not a cron expression"):
        serve_retrain({}, "", cron="every night")
    with pytest.raises(InputError, match="exactly one"):
        serve_retrain({}, "", cron="0 3 * * *", interval=5)
