"""`bigrasp ablate` end to end at toy size: one parent MLflow run and one child per variant × seed
(tagged, with the test metrics and the variant's config as params), the mean ± std table, the
HTML report rendering in headless Chromium, stages shared between variants and cached on re-runs."""
from __future__ import annotations

import re
from pathlib import Path

import mlflow
import pandas as pd
import pytest

from bigrasp import tracking
from bigrasp.experiments import train_and_evaluate
from bigrasp.flows.config import compose
from tests.unit.test_reporting_html import _console_lines, _render

from .toy import TOY

REPO = Path(__file__).resolve().parents[2]
# `ablate` joins conf/config.yaml's defaults when the lead wires it; until then it is added here.
ABLATE = [] if re.search(r"^\s*-\s*ablate:", (REPO / "conf" / "config.yaml").read_text(), re.M) else ["+ablate=default"]
METRICS = ("test/bcacr", "test/precision", "test/recall", "test/iou")


def _ablate(*extra: str) -> dict:
    from bigrasp.flows.ablate import run_ablation

    cfg, yaml = compose([*TOY, "data.name=toyablate", *ABLATE, *extra])
    return run_ablation(cfg, yaml)


@pytest.fixture(scope="module")
def serial(prefect_harness, isolated_home):
    return _ablate("ablate.variants=[baseline7,full]", "ablate.seeds=[0,1]", "ablate.gallery_objects=2")


def _children(parent_id: str) -> list:
    tracking.configure()
    exp = mlflow.get_experiment_by_name("bigrasp-ablation")
    return mlflow.MlflowClient().search_runs([exp.experiment_id], f"tags.mlflow.parentRunId = '{parent_id}'")


def test_one_parent_and_one_tagged_child_per_variant_and_seed(serial):
    parent = mlflow.get_run(serial["run_id"])
    assert parent.info.status == "FINISHED" and parent.data.tags["flow"] == "ablate"
    kids = _children(serial["run_id"])
    assert sorted((r.data.tags["variant"], r.data.tags["seed"]) for r in kids) == [
        ("baseline7", "0"), ("baseline7", "1"), ("full", "0"), ("full", "1")]
    for r in kids:
        assert r.info.status == "FINISHED"
        assert all(0.0 <= r.data.metrics[m] <= 1.0 for m in METRICS)
        assert {"test/mug/bcacr", "test/pan/bcacr"} <= set(r.data.metrics)
        assert r.data.params["variant"] == r.data.tags["variant"]
        assert r.data.params["train.bspn.seed"] == r.data.tags["seed"]


def test_child_params_differ_exactly_in_the_variant_switch(serial):
    by = {(r.data.tags["variant"], r.data.tags["seed"]): r.data.params for r in _children(serial["run_id"])}
    a, b = by[("baseline7", "0")], by[("full", "0")]
    assert {k for k in a.keys() | b.keys() if a.get(k) != b.get(k)} == {"variant", "inference.use_refinement"}
    seeds = {k for k in by[("full", "0")] if by[("full", "0")][k] != by[("full", "1")][k]}
    assert "train.bspn.seed" in seeds and "variant" not in seeds and "inference.use_refinement" not in seeds


def test_baseline7_and_full_share_their_trained_networks(serial):
    for seed in (0, 1):
        done = {r["variant"]: r["computed"] for r in serial["results"] if r["seed"] == seed}
        assert "bspn" in done["baseline7"] and "bspn" not in done["full"]  # trained once, in submission order
        assert "evaluate" in done["full"]                                  # but evaluated with refinement


def test_table_csv_markdown_and_html_report(serial, tmp_path):
    report = serial["report"]
    table = pd.read_csv(report["csv"], index_col="variant")
    assert list(table.index) == ["baseline7", "full"] and (table["n_seeds"] == 2).all()
    runs = pd.read_csv(report["rows_csv"])
    for v in ("baseline7", "full"):
        assert table.loc[v, "bcacr_mean"] == pytest.approx(runs[runs.variant == v].bcacr.mean())
        # the output contacts' balance rate and the pair's, each a rate
        assert 0.0 <= table.loc[v, "balance_ok_rate_mean"] <= 1.0
        assert 0.0 <= table.loc[v, "balance_pair_ok_rate_mean"] <= 1.0
    assert "± " in Path(report["markdown"]).read_text()
    html = Path(report["html"])
    assert html.is_file() and html.parent.parent.name == "ablate"
    arts = {a.path for a in mlflow.MlflowClient().list_artifacts(serial["run_id"], "report")}
    assert "report/report.html" in arts and "report/ablation.csv" in arts
    dom = _render(html, tmp_path, "--dump-dom")
    assert dom.returncode == 0 and _console_lines(dom.stderr) == []
    assert "baseline7" in dom.stdout and "Gallery: B_r per variant" in dom.stdout


def test_a_repeated_configuration_computes_nothing(serial, isolated_home):
    from bigrasp.flows.ablate import split_ids, variant_config, variant_overlay, seed_keys
    from bigrasp.flows.prepare import build_dataset

    cfg, _ = compose([*TOY, "data.name=toyablate", *ABLATE])
    built = build_dataset(cfg)
    train_ids, test_ids, _ = split_ids(built)
    vcfg = variant_config(cfg, variant_overlay("full"), 1, seed_keys())
    assert vcfg["seed"] == cfg["seed"] and vcfg["train"]["bspn"]["seed"] == 1   # the data's seed is kept
    again = train_and_evaluate(vcfg, built["root"], train_ids, test_ids,
                               str(isolated_home / "outputs" / "cache" / "stages"))
    assert again["computed"] == []
    first = next(r for r in serial["results"] if r["variant"] == "full" and r["seed"] == 1)
    assert again["summary"] == first["summary"]


@pytest.mark.slow
def test_dask_runner_runs_variants_on_worker_processes(prefect_harness, isolated_home):
    result = _ablate("ablate.variants=[baseline6,full]", "ablate.seeds=[0]", "ablate.gallery_objects=1",
                     "runner=dask", "runner.workers=2")
    kids = _children(result["run_id"])
    assert sorted(r.data.tags["variant"] for r in kids) == ["baseline6", "full"]
    assert all("test/bcacr" in r.data.metrics for r in kids)
    assert mlflow.get_run(result["run_id"]).data.tags["runner"] == "dask"


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_a_real_cluster_and_tracking_server_give_the_serial_table(prefect_harness, isolated_home, tmp_path):
    """Scale-out as a user runs it: a `dask scheduler`, two `dask worker` processes and an `mlflow
    server` (SQLite backend) on 127.0.0.1, the toy ablation sent to them with `runner.address=` and
    `tracking.uri=`. The workers train and evaluate every variant (a cache of their own) and the
    table equals the serial run's, both with one torch thread per task."""
    import os
    import subprocess
    import sys
    import time

    from distributed import Client
    from prefect.settings import PREFECT_API_URL

    bin_dir = Path(sys.executable).parent
    sched, track = _free_port(), _free_port()
    env = {**os.environ, "PREFECT_API_URL": PREFECT_API_URL.value()}    # the workers report to this server
    env.pop("MLFLOW_TRACKING_URI", None)     # this process's store (mlflow exports it): the config's is the server
    store = tmp_path / "server"
    store.mkdir()
    procs = [subprocess.Popen([str(bin_dir / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(sched),
                               "--no-dashboard"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL),
             subprocess.Popen([str(bin_dir / "mlflow"), "server", "--backend-store-uri", f"sqlite:///{store / 'db.sqlite'}",
                               "--artifacts-destination", (store / "artifacts").as_uri(), "--host", "127.0.0.1",
                               "--port", str(track), "--workers", "1"], env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, start_new_session=True)]
    address, uri = f"tcp://127.0.0.1:{sched}", f"http://127.0.0.1:{track}"
    try:
        time.sleep(3)
        procs += [subprocess.Popen([str(bin_dir / "dask"), "worker", address, "--nthreads", "1", "--nworkers", "1",
                                    "--no-dashboard"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                  for _ in range(2)]
        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=120)
            workers = set(client.run(os.getpid).values())
        common = ("ablate.variants=[baseline7,full]", "ablate.seeds=[0,1]",
                  "ablate.gallery_objects=1")
        serial = _ablate(*common, "+runner.torch_threads=1")          # as on the workers (runner=dask's default)
        cluster = _ablate(*common, "runner=dask", f"runner.address={address}", f"tracking.uri={uri}",
                          f"out_dir={tmp_path / 'cluster_outputs'}")
        assert {r["pid"] for r in cluster["results"]} <= workers and os.getpid() not in workers
        assert sum("bspn" in r["computed"] for r in cluster["results"]) == 2   # trained there, once per seed
        numbers = [c for c in pd.read_csv(serial["report"]["csv"]).columns if c.endswith(("_mean", "_std"))]
        a = pd.read_csv(serial["report"]["csv"], index_col="variant")[numbers]
        b = pd.read_csv(cluster["report"]["csv"], index_col="variant")[numbers]
        pd.testing.assert_frame_equal(a, b)
        logged = mlflow.MlflowClient(tracking_uri=uri).get_run(cluster["run_id"])
        assert logged.data.tags["runner"] == "dask" and logged.info.status == "FINISHED"
        kids = mlflow.MlflowClient(tracking_uri=uri).search_runs(
            [logged.info.experiment_id], f"tags.mlflow.parentRunId = '{cluster['run_id']}'")
        assert len(kids) == 4 and all(k.info.status == "FINISHED" for k in kids)
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            p.wait(timeout=30)
        tracking.configure()       # the rest of the session logs to its own store again
