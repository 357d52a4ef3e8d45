"""Benchmark: `bigrasp ablate` serial vs `runner=dask runner.workers=2` on this machine.

Both runs use the same small, quick-profile-like ablation (a few variants × 2 seeds), the same
pre-built dataset and an empty stage cache each, so both train every network. The serial run uses
torch's default threads (2 on a 2-core laptop); each Dask worker uses 1 thread. With
``--serial-1-thread`` a third run is serial with 1 torch thread: against it the speedup is the
scheduler's alone (the same per-task arithmetic, tasks side by side), against the default serial run
it is what a user gains over letting torch use both cores inside each task. ``--scale K`` multiplies
the training epochs, so the fixed costs (worker start, imports, Prefect) weigh less. Prints JSON:
wall time of each whole command (Prefect's temporary server start included) and of the flow alone,
and the speedups.

    .venv/bin/python scripts/bench_dask.py [--variants baseline5,baseline6,baseline7,full] [--scale 4]
        [--serial-1-thread] [extra overrides…]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SMALL, DEC = "[32,64,64,128,256]", "[128,64,32]"
SIZE = ["data.categories=[mug,pan,pot]", "data.objects_per_category=4", "data.train_per_category=2",
        "data.n_points=512", "data.workers=1", "crowd.n_workers=10",
        "train.sspn.epochs=4", "train.sspn.points_per_object=300",
        "train.correction.epochs=6", "train.correction.n_points=512",
        f"train.correction.encoder_widths={SMALL}", f"train.correction.decoder_widths={DEC}",
        "train.bspn.epochs=24", "train.bspn.K=8", "train.bspn.M=4", "train.bspn.m=3", "train.bspn.n_points=512",
        "train.bspn.batch_size=2", f"train.bspn.enc_widths={SMALL}", f"train.bspn.dec_widths={DEC}",
        "train.bcpn.epochs=12", "train.bcpn.n_points=512", "train.bcpn.batch_size=2",
        f"train.bcpn.enc_widths={SMALL}", f"train.bcpn.dec_widths={DEC}", "inference.refine.max_iters=100",
        "data.name=bench-dask", "ablate.seeds=[0,1]", "ablate.gallery_objects=2"]


EPOCHS = {"train.sspn.epochs": 4, "train.correction.epochs": 6, "train.bspn.epochs": 24, "train.bcpn.epochs": 12}


def _overrides(variants: str, extra: list[str], scale: int = 1) -> list[str]:
    sized = [o for o in SIZE if o.split("=")[0] not in EPOCHS]
    return [*sized, *(f"{k}={v * scale}" for k, v in EPOCHS.items()), f"ablate.variants=[{variants}]", *extra]


def child(mode: str, out_dir: str, overrides: list[str]) -> None:
    """One `bigrasp ablate` in this process; prints {"flow_s": ...} as its last line."""
    from bigrasp.flows.cli import offline_prefect_env

    offline_prefect_env()
    from bigrasp.flows.ablate import run_ablation
    from bigrasp.flows.config import compose

    runner = {"dask": ["runner=dask", "runner.workers=2"], "serial1": ["+runner.torch_threads=1"]}.get(mode, [])
    cfg, yaml = compose([*overrides, *runner, f"out_dir={out_dir}"])
    if mode == "prepare":
        from bigrasp.flows.prepare import build_dataset

        build_dataset(cfg)
        print(json.dumps({"flow_s": 0.0}))
        return
    start = time.perf_counter()
    result = run_ablation(cfg, yaml)
    print(json.dumps({"flow_s": time.perf_counter() - start, "table": result["report"]["markdown_table"]}))


def _run(mode: str, home: Path, overrides: list[str]) -> dict:
    env = {**os.environ, "BIGRASP_HOME": str(home)}
    env.pop("MLFLOW_TRACKING_URI", None)
    out_dir = str(home / f"outputs-{mode}")
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, __file__, "--child", mode, "--out-dir", out_dir, "--", *overrides],
                          env=env, cwd=REPO, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        sys.stderr.write(proc.stderr[-4000:])
        raise SystemExit(f"{mode} run failed ({proc.returncode})")
    return {"command_s": round(wall, 1), **json.loads(proc.stdout.strip().splitlines()[-1])}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--variants", default="baseline5,baseline6,baseline7,full")
    ap.add_argument("--child", default=None)
    ap.add_argument("--out-dir", default=None)
    ap.add_argument("--home", default=None, help="project home for the runs (default: a temporary folder)")
    ap.add_argument("--scale", type=int, default=1, help="multiply the training epochs by this")
    ap.add_argument("--serial-1-thread", action="store_true", help="also time serial with 1 torch thread")
    ap.add_argument("overrides", nargs="*")
    args = ap.parse_args()
    if args.child:
        return child(args.child, args.out_dir, args.overrides)
    overrides = _overrides(args.variants, args.overrides, args.scale)
    home = Path(args.home or tempfile.mkdtemp(prefix="bigrasp-bench-dask-"))
    _run("prepare", home, overrides)                      # the dataset, shared by both runs
    serial, dask = _run("serial", home, overrides), _run("dask", home, overrides)
    table = serial.pop("table", "")
    dask.pop("table", None)
    print(table)
    out = {"cpu_count": os.cpu_count(), "variants": args.variants, "seeds": 2, "scale": args.scale,
           "serial": serial, "dask_2_workers": dask,
           "speedup_command": round(serial["command_s"] / dask["command_s"], 2),
           "speedup_flow": round(serial["flow_s"] / dask["flow_s"], 2), "target": 1.6}
    if args.serial_1_thread:
        one = _run("serial1", home, overrides)
        one.pop("table", None)
        out.update({"serial_1_thread": one, "speedup_flow_vs_1_thread": round(one["flow_s"] / dask["flow_s"], 2)})
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
