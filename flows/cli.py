"""The `bigrasp` command: the top layer of the project.

It parses the command line, composes the Hydra configuration (``bigrasp.flows.config``) and
launches the flows, importing them lazily inside the commands so that ``bigrasp --help`` starts
without Prefect. The flows, the tasks and the library below it never import this module
(tests/unit/test_import_boundary.py).
"""
from __future__ import annotations

import argparse
import json
import logging
import os
import signal
import sys
import threading
from collections.abc import Sequence
from pathlib import Path

from bigrasp.errors import InputError

COMMANDS = {
    "prepare": "build a dataset (the embedded default, or data=meshes data.path=DIR)",
    "run": "the main job on the embedded default data",
    "predict": "contacts (and optionally grasps and a lift test) for your meshes",
    "bench": "performance figures as JSON",
    "ui": "the MLflow UI over the project's store, on 127.0.0.1",
    "ablate": "the paper's ablation: baselines 1-7 and the full model over several seeds",
    "study": "robustness | generalisation | single_hand (paper Fig. 7-9)",
    "retrain": "re-train once if the data changed; promote the candidate only when not worse",
    "serve": "scheduled re-training with model promotion, served as a Prefect deployment",
}


def _temporary_server() -> bool:
    """Whether the command runs Prefect's temporary server (no server of the user's, ``PREFECT_API_URL``)."""
    return not os.environ.get("PREFECT_API_URL")


def offline_prefect_env() -> None:
    """Prefect on an offline laptop: no analytics, a patient ephemeral server, our loggers shown.

    Without a Prefect server of the user's (``PREFECT_API_URL``), each command starts a temporary
    one; here it gets a database of its own, removed at exit, so that commands run side by side
    (a `predict` beside a training, two `prepare`s) do not migrate and write one SQLite file at
    once, and its own log is kept to critical messages: at exit it flushes its event queue while
    being cancelled and would print several tracebacks after the command's own lines. Task results
    (Prefect's cache) stay in the shared result storage either way."""
    os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
    os.environ.setdefault("DO_NOT_TRACK", "1")
    os.environ.setdefault("PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS", "90")
    os.environ.setdefault("PREFECT_LOGGING_EXTRA_LOGGERS", "bigrasp")
    os.environ.setdefault("PREFECT_RESULTS_PERSIST_BY_DEFAULT", "true")
    os.environ.setdefault("MLFLOW_ENABLE_ASYNC_LOGGING", "false")
    os.environ.setdefault("GIT_PYTHON_REFRESH", "quiet")
    # Two retries, not five with exponential backoff: a job scheduler's SIGTERM to the process group
    # stops the ephemeral server with the command, and each of the crash report's calls would then
    # retry for about 30 s (a run stopped during BSPN exited after 156 s with five, 15 s with one)
    os.environ.setdefault("PREFECT_CLIENT_MAX_RETRIES", "2")
    if _temporary_server():
        os.environ.setdefault("PREFECT_SERVER_LOGGING_LEVEL", "CRITICAL")
        needs_db = "PREFECT_SERVER_DATABASE_CONNECTION_URL" not in os.environ
        needs_logging = "PREFECT_LOGGING_SETTINGS_PATH" not in os.environ
        if needs_db or needs_logging:
            import atexit
            import shutil
            import tempfile

            folder = tempfile.mkdtemp(prefix="bigrasp-prefect-")
            atexit.register(shutil.rmtree, folder, True)   # registered first: runs after Prefect's own
            if needs_db:
                os.environ["PREFECT_SERVER_DATABASE_CONNECTION_URL"] = f"sqlite+aiosqlite:///{folder}/prefect.db"
            written = server_logging_settings(Path(folder) / "logging.yml") if needs_logging else None
            if written:
                os.environ["PREFECT_LOGGING_SETTINGS_PATH"] = str(written)


def server_logging_settings(path: Path) -> Path | None:
    """Prefect's own logging settings with ``ServerShutdownCancellations`` on SQLAlchemy's async
    pool, written to ``path`` (None where Prefect's file is not found: its defaults then apply).

    The temporary server is a subprocess (uvicorn) that Prefect stops with SIGTERM when the command
    exits; a filter installed in the command's own process never sees its records. Prefect reads
    ``PREFECT_LOGGING_SETTINGS_PATH`` in both processes, so both get the filter. Prefect is located,
    not imported: its settings are read at import, after this environment is set."""
    import importlib.util

    import yaml

    spec = importlib.util.find_spec("prefect")
    source = Path(list(spec.submodule_search_locations)[0]) / "logging" / "logging.yml" if spec else None
    if source is None or not source.is_file():
        return None
    config = yaml.safe_load(source.read_text())
    config.setdefault("filters", {})["bigrasp_server_shutdown"] = {
        "()": f"{ServerShutdownCancellations.__module__}.{ServerShutdownCancellations.__qualname__}"}
    for name in ServerShutdownCancellations.LOGGERS:
        config.setdefault("loggers", {})[name] = {"filters": ["bigrasp_server_shutdown"]}
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    return path


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="bigrasp", description="Bimanual grasp planning from human preference.")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in ("prepare", "run", "bench", "retrain", "ablate"):
        sp = sub.add_parser(name, help=COMMANDS[name])
        sp.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. data.objects_per_category=3 seed=7")
    st = sub.add_parser("study", help=COMMANDS["study"])
    st.add_argument("name", choices=("robustness", "generalisation", "single_hand"))
    st.add_argument("overrides", nargs="*", help="Hydra overrides")
    sv = sub.add_parser("serve", help=COMMANDS["serve"])
    when = sv.add_mutually_exclusive_group(required=True)
    when.add_argument("--cron", help='cron schedule, e.g. "0 3 * * *" (03:00 daily)')
    when.add_argument("--interval", type=float, metavar="SECONDS", help="run every SECONDS instead")
    sv.add_argument("--name", default="bigrasp-retrain", help="deployment name")
    sv.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. retrain.tolerance=0.01")
    ui = sub.add_parser("ui", help=COMMANDS["ui"])
    ui.add_argument("--port", type=int, default=5000)
    ui.add_argument("--host", default="127.0.0.1", help="bind address (loopback by default)")
    pr = sub.add_parser("predict", help=COMMANDS["predict"])
    pr.add_argument("meshes", nargs="+", metavar="MESH")
    pr.add_argument("--out", required=True, help="output folder: DIR/<mesh stem>/contacts.json …")
    pr.add_argument("--model", default=None, help="a model folder, a registry version/alias (default: champion)")
    pr.add_argument("--grasp", action="store_true", help="also synthesise both hands' poses")
    pr.add_argument("--simulate", action="store_true", help="also run the PyBullet lift test (implies --grasp)")
    pr.add_argument("--check", action="store_true",
                    help="choose the grasp among the optimiser's candidates by perturbed simulated lifts "
                         "(grasp.study.verify; implies --simulate)")
    pr.add_argument("--units", choices=("m", "mm", "auto"), default=None,
                    help="the meshes' units (default: the config's data.units, auto)")
    pr.add_argument("--up", choices=("z", "y"), default=None, help="the meshes' up axis (default: data.up, z)")
    pr.add_argument("--mass", metavar="KG", default=None,
                    help="the objects' mass in kg for the lift test, for every MESH given (default: a "
                         "<mesh stem>.mass.txt beside the mesh, else the YCB/category table, else density x volume)")
    pr.add_argument("--set", dest="overrides", action="append", default=[],
                    help="a Hydra override for the prediction config (repeatable)")
    return p


def _compose(overrides: Sequence[str]) -> tuple[dict, str]:
    from .config import compose

    return compose(list(overrides))


def _print_errors(errors: list[dict]) -> None:
    for e in errors:
        print(f"error: {e['source']}: {e['reason']}", file=sys.stderr)


def cmd_prepare(args) -> int:
    from .prepare import prepare_flow

    cfg, yaml = _checked_config(args.overrides)
    result = prepare_flow(cfg, yaml)
    _summarise_dataset(result)
    _print_errors(result["errors"])
    return 1 if result["errors"] else 0


def _summarise_dataset(result: dict) -> None:
    counts = result.get("counts", {})
    print(f"dataset: {result['root']} ({len(result['specs'])} objects)")
    cov, rho = result.get("coverage", {}), result.get("spearman", {})
    for cat, c in sorted(counts.items()):
        extra = f"  coverage {cov[cat]:.2f}" if cat in cov else ""
        extra += f"  rank-fit rho {rho[cat]:.3f}" if cat in rho else ""
        val = f"  val {c['val']:3d}" if c.get("val") else ""
        print(f"  {cat:12s} train {c['train']:3d}  test {c['test']:3d}{val}{extra}")
    for p in result.get("pictures", [])[:3]:
        print(f"  picture: {p}")


def _checked_config(overrides: Sequence[str]) -> tuple[dict, str]:
    """``_compose``, then every group a flow reads later checked now (``bigrasp.flows.config.check_groups``):
    a bad value is one line before any work starts."""
    from .config import check_groups

    cfg, yaml = _compose(overrides)
    check_groups(cfg)
    return cfg, yaml


def _run_flow(flow, overrides: list[str]) -> int:
    """Compose and check ``overrides`` (``_checked_config``), run ``flow(cfg, yaml)``, print its
    summary lines and errors."""
    cfg, yaml = _checked_config(overrides)
    result = flow(cfg, yaml)
    for line in result.get("summary", []):
        print(line)
    _print_errors(result.get("errors", []))
    return 1 if result.get("errors") else 0


def cmd_run(args) -> int:
    from .pipeline import pipeline_flow

    return _run_flow(pipeline_flow, args.overrides)


def cmd_bench(args) -> int:
    from bigrasp.bench import run_bench

    cfg, _ = _compose(args.overrides)
    print(json.dumps(run_bench(cfg), indent=2))
    return 0


def _print_written(path: str) -> None:
    """``wrote <path>`` as each mesh finishes; after a sim.json, the lift's outcome in words."""
    print(f"wrote {path}", flush=True)
    if Path(path).name == "sim.json":
        from bigrasp.grasp.outcome import outcome_text

        trial = json.loads(Path(path).read_text()).get("trial", {})
        print(f"  {Path(path).parent.name}: {outcome_text(trial)}", flush=True)


def predict_overrides(args) -> list[str]:
    """The config overrides of `bigrasp predict`: ``--set`` ones, then ``--units``/``--up`` only when
    given (a flag's default must not undo `--set data.units=mm`), then ``grasp.check`` for ``--check``."""
    flags = [f"data.{key}={value}" for key, value in (("units", args.units), ("up", args.up)) if value is not None]
    return list(args.overrides) + flags + (["grasp.check=true"] if args.check else [])


def predict_mass(args) -> float | None:
    """``--mass KG`` as a positive finite number of kg (None when not given); anything else is an
    ``InputError`` (``error: --mass: expected one positive number of kilograms, got '0'``)."""
    if args.mass is None:
        return None
    from bigrasp.grasp.masses import parse_mass

    return parse_mass(args.mass, "--mass")


def cmd_predict(args) -> int:
    mass = predict_mass(args)          # a bad --mass is one line before any work starts
    from .predict import run_predict

    overrides = predict_overrides(args)
    cfg, _ = _compose(overrides)
    simulate = args.simulate or args.check
    result = run_predict(cfg, args.meshes, args.out, model=args.model,
                         grasp=args.grasp or simulate, simulate=simulate, on_written=_print_written, mass=mass)
    _print_errors(result["errors"])
    return 1 if result["errors"] else 0


def cmd_ablate(args) -> int:
    from .ablate import run_ablation

    return _run_flow(run_ablation, args.overrides)


def cmd_study(args) -> int:
    from .studies import run_study

    return _run_flow(run_study, [f"+study={args.name}", *args.overrides])


def cmd_retrain(args) -> int:
    from .retrain import retrain_flow

    return _run_flow(retrain_flow, args.overrides)


def cmd_serve(args) -> int:
    from .serve import serve_retrain

    cfg, yaml = _compose(args.overrides)
    serve_retrain(cfg, yaml, cron=args.cron, interval=args.interval, name=args.name)
    return 0


def cmd_ui(args) -> int:
    from bigrasp import tracking

    uri = tracking.tracking_uri()
    cmd = [sys.executable, "-m", "mlflow", "ui", "--backend-store-uri", uri, "--host", args.host,
           "--port", str(args.port)]
    if uri.startswith("sqlite:///"):
        cmd += ["--default-artifact-root", tracking.artifact_root().as_uri()]
    print(f"MLflow UI on http://{args.host}:{args.port} over {uri} (Ctrl-C to stop)", file=sys.stderr)
    return run_server(cmd)


def run_server(cmd: list[str], grace_s: float = 10.0) -> int:
    """Run a server command in a process group of its own until it exits; stopped by Ctrl-C or
    SIGTERM, the whole group goes (``mlflow ui`` forks uvicorn workers that would otherwise be left
    running, holding the port), SIGKILL after ``grace_s``."""
    import subprocess

    child = subprocess.Popen(cmd, start_new_session=True)
    try:
        return child.wait()
    finally:
        if child.poll() is None:
            _stop_group(child, grace_s)


def _stop_group(child, grace_s: float) -> None:
    import subprocess

    for sig, wait in ((signal.SIGTERM, grace_s), (signal.SIGKILL, None)):
        try:
            os.killpg(child.pid, sig)
        except ProcessLookupError:
            return
        try:
            child.wait(timeout=wait)
            return
        except subprocess.TimeoutExpired:
            continue


class InputErrorsWithoutTraceback(logging.Filter):
    """A bad input (``InputError``) is reported as one line, ``error: <input>: <reason>``, by ``main``;
    Prefect's engine also logs every failed task and flow with its traceback. This drops the
    traceback of those records (their one-line message stays); other exceptions keep theirs."""

    LOGGERS = ("prefect.task_runs", "prefect.flow_runs")

    def filter(self, record: logging.LogRecord) -> bool:
        if record.exc_info and isinstance(record.exc_info[1], InputError):
            record.exc_info, record.exc_text = None, None
        return True


class ServerShutdownCancellations(logging.Filter):
    """The temporary Prefect server (a subprocess) is stopped when the command exits, its tasks
    cancelled; SQLAlchemy's pool then logs, at ERROR with a traceback, each database connection
    whose rollback the cancellation interrupted ("Exception during reset or similar"). Nothing is
    lost (the server's database is removed at exit), so only those records are dropped; any other
    record of the pool, and a cancellation logged elsewhere, are kept. Installed through Prefect's
    logging settings (``server_logging_settings``), which the server's process reads too."""

    LOGGERS = ("sqlalchemy.pool.impl.AsyncAdaptedQueuePool",)

    def filter(self, record: logging.LogRecord) -> bool:
        import asyncio

        return not (record.exc_info and isinstance(record.exc_info[1], asyncio.CancelledError))


def _install_filter(kind: type[logging.Filter]) -> None:
    for name in kind.LOGGERS:
        logger = logging.getLogger(name)
        if not any(isinstance(f, kind) for f in logger.filters):
            logger.addFilter(kind())


STOPPED = ("stopped: completed stages are kept (trained networks, evaluations, grasp trials) and the "
           "same command resumes from them")


class Terminated(KeyboardInterrupt):
    """SIGTERM, the way job schedulers stop work: raised in the main thread like Ctrl-C."""


def _raise_terminated(signum, frame):
    raise Terminated()


def _stop_signal_of(exc: BaseException | None) -> int | None:
    """The signal number that ``exc`` stands for (SIGTERM raised as `Terminated` or Prefect's
    `TerminationSignal`; SIGINT as `KeyboardInterrupt`), or None."""
    if isinstance(exc, Terminated):
        return signal.SIGTERM
    prefect_exceptions = sys.modules.get("prefect.exceptions")
    if prefect_exceptions is not None and isinstance(exc, prefect_exceptions.TerminationSignal):
        return exc.signal
    if isinstance(exc, KeyboardInterrupt):
        return signal.SIGINT
    return None


class RedeliverSwallowedStops:
    """A ``sys.unraisablehook`` that sends a stop signal again when its exception was swallowed.

    Python runs a signal's handler at the next point the main thread executes Python code, which
    may be inside a finaliser (``__del__``, a weakref callback run by the garbage collector).
    There an exception cannot propagate: Python prints "Exception ignored in ..." with a traceback
    and goes on. A SIGTERM whose handler raised inside one was lost, and the run it should have
    stopped went on to the end (seen during BSPN training: raised in a `WeakKeyDictionary`
    callback). This hook sends the same signal to the process again, from a short-lived thread, so
    that the handler runs once more outside the finaliser; every other unraisable exception goes
    to the hook that was there before."""

    def __init__(self, previous):
        self.previous = previous

    def __call__(self, unraisable) -> None:
        signum = _stop_signal_of(unraisable.exc_value)
        if signum is None:
            self.previous(unraisable)
            return
        again = threading.Timer(0.05, os.kill, (os.getpid(), signum))
        again.daemon = True
        again.start()


def _install_redelivery() -> None:
    if not isinstance(sys.unraisablehook, RedeliverSwallowedStops):
        sys.unraisablehook = RedeliverSwallowedStops(sys.unraisablehook)


def _stopped_by_signal(exc: BaseException) -> int | None:
    """The exit code of a command stopped by a signal: 143 (SIGTERM) or 130 (Ctrl-C), found also
    behind the errors raised while it was handled (a Prefect server stopped by the same signal
    cannot record the crash); None for any other failure."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        signum = _stop_signal_of(exc)
        if signum is not None:
            return 128 + signum
        exc = exc.__cause__ or exc.__context__
    return None


def _drop_undeliverable_prefect_items() -> int:
    """Empty the queues of Prefect's client services (its events and API-log workers) and return
    how many items were dropped. A command stopped by a signal runs its temporary Prefect server
    as a child of its process group, stopped by the same signal; at exit Prefect would still try
    to deliver every queued event to it, each failing after about 7 s (30 queued events kept a
    stopped run alive for minutes). The temporary server's database is removed at exit, so nothing
    is lost. With a server of the user's (``PREFECT_API_URL``), Prefect delivers them as usual."""
    import queue

    services = "prefect._internal.concurrency.services"
    if not _temporary_server() or services not in sys.modules:     # no Prefect service started yet
        return 0
    QueueService = sys.modules[services].QueueService

    dropped = 0
    for service in [s for s in list(QueueService._instances.values()) if isinstance(s, QueueService)]:
        while True:
            try:
                item = service._queue.get_nowait()
            except queue.Empty:
                break
            if item is None:                    # a stop signal: leave it for the service
                service._queue.put_nowait(None)
                break
            service._queue.task_done()
            dropped += 1
    return dropped


def _stop(code: int) -> int:
    from bigrasp import tracking

    _drop_undeliverable_prefect_items()
    ended = tracking.end_open_runs("KILLED")
    print(STOPPED + (f"; MLflow run(s) {', '.join(ended)} marked KILLED" if ended else ""), file=sys.stderr)
    return code


def main(argv: Sequence[str] | None = None) -> int:
    offline_prefect_env()
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    _install_filter(InputErrorsWithoutTraceback)
    _install_redelivery()
    args = _parser().parse_args(argv)
    handler = {"prepare": cmd_prepare, "run": cmd_run, "bench": cmd_bench, "predict": cmd_predict,
               "ui": cmd_ui, "retrain": cmd_retrain, "serve": cmd_serve,
               "ablate": cmd_ablate, "study": cmd_study}[args.command]
    in_main = threading.current_thread() is threading.main_thread()
    before = signal.signal(signal.SIGTERM, _raise_terminated) if in_main else None
    try:
        return handler(args)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except BaseException as exc:
        code = _stopped_by_signal(exc)
        if code is None:
            raise
        return _stop(code)
    finally:
        if in_main:
            signal.signal(signal.SIGTERM, before)


if __name__ == "__main__":
    sys.exit(main())
