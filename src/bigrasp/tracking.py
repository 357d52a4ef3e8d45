"""MLflow tracking: the only module that imports mlflow.

The tracking URI is always set explicitly (MLflow >= 3.13 refuses a bare ``mlruns/`` folder):
``$MLFLOW_TRACKING_URI`` when set, else the configured ``tracking.uri``, else
``sqlite:///<home>/mlruns/mlflow.db`` with artifacts under ``<home>/mlruns/artifacts``.
"""
from __future__ import annotations

import contextlib
import json
import logging
import os
import socket
import subprocess
import tempfile
import time
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import mlflow
from mlflow.entities import Metric, Param
from mlflow.tracking import MlflowClient

from .paths import checkout_dir, resolve_under_home

log = logging.getLogger(__name__)
MODEL_NAME = "bigrasp"
CHAMPION = "champion"


def store_dir(root: str | None = None) -> Path:
    return resolve_under_home(root or "mlruns")


_SET_BY_US: set[str] = set()  # mlflow.set_tracking_uri also writes MLFLOW_TRACKING_URI into os.environ


def tracking_uri(configured: str | None = None, root: str | None = None) -> str:
    """``$MLFLOW_TRACKING_URI`` when the USER set it (not the copy MLflow leaves in the
    environment after ``configure``), else ``configured``, else the project's SQLite store."""
    env = os.environ.get("MLFLOW_TRACKING_URI")
    if env and env not in _SET_BY_US:
        return env
    if configured:
        return configured
    return f"sqlite:///{store_dir(root) / 'mlflow.db'}"


def artifact_root(root: str | None = None) -> Path:
    return store_dir(root) / "artifacts"


def configure(configured_uri: str | None = None, root: str | None = None) -> str:
    """Point mlflow at the project's store; returns the URI in use."""
    uri = tracking_uri(configured_uri, root)
    if uri.startswith("sqlite:///"):
        Path(uri[len("sqlite:///"):]).parent.mkdir(parents=True, exist_ok=True)
    env = os.environ.get("MLFLOW_TRACKING_URI")
    user_env = env if env not in _SET_BY_US else None
    mlflow.set_tracking_uri(uri)
    mlflow.set_registry_uri(uri)
    if uri != user_env:
        _SET_BY_US.add(uri)
    for name in ("alembic", "mlflow"):   # store creation chatter would break one-line errors
        logging.getLogger(name).setLevel(logging.WARNING)
    if uri.startswith("sqlite:///"):
        _create_sqlite_store(uri)
    return uri


_CREATED: set[str] = set()


def _create_sqlite_store(uri: str) -> None:
    """Open the SQLite store (tracking and registry) once per process under a file lock beside it.
    Opening a new store creates and migrates its tables; two commands started at once in a fresh
    home (two ``prepare``s, a ``predict`` beside a ``run``) would otherwise migrate one file at the
    same time, and one fails (``table _alembic_tmp_experiments already exists``)."""
    if uri in _CREATED:
        return
    from .file_lock import locked

    with locked(uri[len("sqlite:///"):] + ".lock"):
        client = MlflowClient(tracking_uri=uri, registry_uri=uri)
        client.search_experiments(max_results=1)
        client.search_registered_models(max_results=1)
    _CREATED.add(uri)


def ensure_experiment(name: str, root: str | None = None) -> str:
    """Create the experiment with an absolute artifact location under ``mlruns/artifacts``."""
    client = MlflowClient()
    exp = client.get_experiment_by_name(name)
    if exp is not None:
        return exp.experiment_id
    location = (artifact_root(root) / name).resolve()
    location.mkdir(parents=True, exist_ok=True)
    return client.create_experiment(name, artifact_location=location.as_uri())


def git_commit(cwd: Path | None = None) -> str:
    """The commit of the code that runs (the checkout holding this package), "-dirty" if edited."""
    where = cwd or checkout_dir() or Path(__file__).resolve().parent
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=where, capture_output=True, text=True, timeout=10)
        commit = out.stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=where,
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return (commit + ("-dirty" if dirty else "")) if commit else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def flatten(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def start_run(experiment: str, run_name: str, config: Mapping[str, Any], *, config_yaml: str = "",
              tags: Mapping[str, str] | None = None, parent_run_id: str | None = None,
              root: str | None = None, uri: str | None = None) -> str:
    """Create a run with the resolved config (params + YAML artifact) and the git commit; returns
    its id. Runs are addressed by id (never the thread-local active run) so that tasks in any
    thread or worker process can log to them."""
    configure(uri, root)
    exp_id = ensure_experiment(experiment, root)
    from .experiments.stage_cache import numeric_env  # lazily: the package pulls in torch

    env = {k: str(v) for k, v in numeric_env().items()}   # the thread count changes trained weights
    all_tags = {"git_commit": git_commit(), **env, "mlflow.runName": run_name, **_owner(), **(tags or {})}
    if parent_run_id:
        all_tags["mlflow.parentRunId"] = parent_run_id
    else:
        end_runs_of_dead_processes()
    client = MlflowClient()
    run_id = client.create_run(exp_id, run_name=run_name, tags=all_tags).info.run_id
    _OPEN[run_id] = mlflow.get_tracking_uri()
    params = [Param(k, str(v)[:500]) for k, v in flatten(config).items()]
    for chunk in _chunks(params, 100):
        client.log_batch(run_id, params=chunk)
    client.log_text(run_id, config_yaml or json.dumps(dict(config), indent=2, default=str),
                    "config/resolved.yaml")
    return run_id


def end_run(run_id: str, status: str = "FINISHED") -> None:
    MlflowClient().set_terminated(run_id, status=status)
    _OPEN.pop(run_id, None)


# Runs this process started and has not ended, with their store: a command stopped by a signal
# ends them (``end_open_runs``). A process killed outright (SIGKILL, a lost machine) cannot, so every
# run says which process owns it (tags ``bigrasp.host``, ``bigrasp.pid``) and the next top-level run
# started against the store ends those whose process is gone (``end_runs_of_dead_processes``).
_OPEN: dict[str, str] = {}
OWNER_TAGS = ("bigrasp.host", "bigrasp.pid")


def _owner() -> dict[str, str]:
    return {"bigrasp.host": socket.gethostname(), "bigrasp.pid": str(os.getpid())}


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:   # someone else's process: alive
        return True
    return True


def end_open_runs(status: str = "KILLED") -> list[str]:
    """End every run this process started and has not ended; returns their ids. For a command
    stopped by SIGTERM or Ctrl-C, whose orchestration may no longer run its own clean-up."""
    ended = []
    for run_id, uri in list(_OPEN.items()):
        try:
            MlflowClient(uri).set_terminated(run_id, status=status)
            ended.append(run_id)
        except Exception as exc:  # noqa: BLE001 - one unreachable store must not keep the others open
            log.warning("could not end MLflow run %s: %s", run_id, exc)
        _OPEN.pop(run_id, None)
    return ended


def end_runs_of_dead_processes(status: str = "KILLED") -> list[str]:
    """End the RUNNING runs of the current store whose owning process (on this host) no longer
    exists; returns their ids. Runs of other hosts, and runs without owner tags, are left alone."""
    client, host = MlflowClient(), socket.gethostname()
    ids = [e.experiment_id for e in client.search_experiments()]
    if not ids:
        return []
    ended = []
    for r in client.search_runs(ids, "attributes.status = 'RUNNING'", max_results=1000):
        tags = r.data.tags
        pid = tags.get("bigrasp.pid", "")
        if tags.get("bigrasp.host") == host and pid.isdigit() and not _alive(int(pid)):
            client.set_terminated(r.info.run_id, status=status)
            ended.append(r.info.run_id)
    if ended:
        log.warning("ended %d MLflow run(s) left RUNNING by a process that no longer exists: %s",
                    len(ended), ", ".join(ended))
    return ended


@contextlib.contextmanager
def run(experiment: str, run_name: str, config: Mapping[str, Any], **kwargs) -> Iterator[str]:
    """``start_run`` … ``end_run`` as a context manager; a failure marks the run FAILED."""
    run_id = start_run(experiment, run_name, config, **kwargs)
    try:
        yield run_id
    except BaseException:
        end_run(run_id, "FAILED")
        raise
    end_run(run_id)


def _chunks(items: list, n: int) -> Iterator[list]:
    for i in range(0, len(items), n):
        yield items[i:i + n]


def log_metrics(run_id: str, metrics: Mapping[str, float], step: int | None = None) -> None:
    ts = int(time.time() * 1000)
    clean = [Metric(k, float(v), ts, step or 0) for k, v in metrics.items()
             if v is not None and float(v) == float(v)]
    for chunk in _chunks(clean, 500):
        MlflowClient().log_batch(run_id, metrics=chunk)


def log_artifact(run_id: str, path: str | Path, artifact_path: str | None = None) -> None:
    p = Path(path)
    client = MlflowClient()
    if p.is_dir():
        client.log_artifacts(run_id, str(p), artifact_path)
    elif p.exists():
        client.log_artifact(run_id, str(p), artifact_path)


def set_tags(run_id: str, tags: Mapping[str, str]) -> None:
    client = MlflowClient()
    for k, v in tags.items():
        client.set_tag(run_id, k, str(v))


def run_metrics(run_id: str) -> dict[str, float]:
    return dict(MlflowClient().get_run(run_id).data.metrics)


def register_model_set(run_id: str, artifact_path: str = "model", name: str = MODEL_NAME,
                       alias: str | None = CHAMPION, description: str = "") -> str:
    """Register the run's ``artifact_path`` folder (the checkpoint set) as a new version of ``name``."""
    client = MlflowClient()
    try:
        client.get_registered_model(name)
    except mlflow.exceptions.MlflowException:
        client.create_registered_model(name, description="bigrasp model set (SSPN, CM, BSPN, BCPN)")
    run_info = client.get_run(run_id).info
    source = f"{run_info.artifact_uri}/{artifact_path}"
    mv = client.create_model_version(name, source=source, run_id=run_id, description=description)
    if alias:
        client.set_registered_model_alias(name, alias, mv.version)
    return str(mv.version)


def champion_version(name: str = MODEL_NAME, alias: str = CHAMPION) -> str | None:
    client = MlflowClient()
    try:
        return str(client.get_model_version_by_alias(name, alias).version)
    except mlflow.exceptions.MlflowException:
        return None


def set_alias(version: str, name: str = MODEL_NAME, alias: str = CHAMPION) -> None:
    MlflowClient().set_registered_model_alias(name, alias, version)


def version_run_id(version: str, name: str = MODEL_NAME) -> str:
    """The run that logged registered model version ``version``."""
    return MlflowClient().get_model_version(name, str(version)).run_id


def last_tagged_run(experiment: str, tag: str) -> dict | None:
    """``{"run_id", tag's value as "fingerprint"}`` of the newest FINISHED run of ``experiment``
    that carries ``tag``, or None (no such experiment or run)."""
    client = MlflowClient()
    exp = client.get_experiment_by_name(experiment)
    if exp is None:
        return None
    runs = client.search_runs([exp.experiment_id], filter_string=f"tags.{tag} != '' and "
                              "attributes.status = 'FINISHED'", order_by=["attributes.start_time DESC"],
                              max_results=1)
    return {"run_id": runs[0].info.run_id, "fingerprint": runs[0].data.tags[tag]} if runs else None


def download_model_set(ref: str | None, dest: Path | None = None, name: str = MODEL_NAME) -> Path:
    """Resolve a model reference to a local folder of checkpoints.

    ``ref`` may be a local folder, ``models:/bigrasp@alias``, ``models:/bigrasp/3``, a bare version
    number, an alias name, or None (the champion). Raises LookupError when nothing matches.
    """
    if ref and Path(ref).expanduser().is_dir():
        return Path(ref).expanduser().resolve()
    client = MlflowClient()
    try:
        if ref is None or ref == "":
            mv = client.get_model_version_by_alias(name, CHAMPION)
        elif ref.startswith("models:/"):
            body = ref[len("models:/"):]
            mname, _, rest = body.partition("@") if "@" in body else body.partition("/")
            mv = (client.get_model_version_by_alias(mname, rest) if "@" in body
                  else client.get_model_version(mname, rest))
        elif ref.isdigit():
            mv = client.get_model_version(name, ref)
        else:
            mv = client.get_model_version_by_alias(name, ref)
    except mlflow.exceptions.MlflowException as exc:
        raise LookupError(f"no model '{ref or name + '@' + CHAMPION}' in the registry") from exc
    dest = dest or Path(tempfile.mkdtemp(prefix="bigrasp-model-"))
    try:
        local = mlflow.artifacts.download_artifacts(artifact_uri=mv.source, dst_path=str(dest))
    except (mlflow.exceptions.MlflowException, OSError) as exc:   # registered, but its files are gone
        raise LookupError(f"model '{ref or name + '@' + CHAMPION}' (version {mv.version}) is registered "
                          f"but its artifacts at {mv.source} cannot be read: {str(exc)[:120]}") from exc
    return Path(local)
