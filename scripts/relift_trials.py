"""Lift the grasps of an earlier grasp stage again under the current lift test.

Each ``grasp.json`` of a ``bigrasp run`` cache (``<out_dir>/cache/grasp-trial/*/``, with its
``sim.json`` naming the object and method) is lifted twice: as it was synthesised ("raw", the test
alone), and seated on the collision shape as the grasp stage now seats it; the seated grasp is also
lifted ``--repeats`` times perturbed (<= 2 mm, <= 2 deg, load order alternated) and once in MuJoCo.
Writes ``relift.csv`` (one row per trial), ``table1.csv`` (success per method, raw and seated) and
``metrics.json`` (``bigrasp.reporting.lift_physics``) into ``--out``.

    python scripts/relift_trials.py --cache outputs/cache/grasp-trial --data data/default --out relift
"""
from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd


def _grasps(path: Path):
    from bigrasp.grasp.types import HandGrasp
    hands = json.loads(path.read_text())["hands"]
    return [HandGrasp(side, np.asarray(h["position"]), np.asarray(h["quaternion_xyzw"]), np.asarray(h["joints"]),
                      energy=h.get("energy", float("nan"))) for side, h in hands.items()]


def relift(folder: str, data: str, repeats: int, hands: str) -> dict:
    import torch
    torch.set_num_threads(1)
    from bigrasp.datasets import load_dataset
    from bigrasp.grasp.lift_repeats import cross_sim_lift, repeat_fields, repeat_lifts
    from bigrasp.grasp.masses import object_mass
    from bigrasp.grasp.study import GraspStudyConfig, hand_urdfs
    from bigrasp.sim.lift import lift_test
    from bigrasp.sim.placement import seat_grasps

    folder = Path(folder)
    trial = json.loads((folder / "sim.json").read_text())["trial"]
    rec = load_dataset(data).record(trial["object"])
    cfg = GraspStudyConfig()
    urdfs = hand_urdfs(hands)
    mass, _ = object_mass(rec.mesh_path, rec.category, cfg.masses, cfg.ycb_sources)
    grasps = _grasps(folder / "grasp.json")
    row = {"object": rec.id, "category": rec.category, "method": trial["method"],
           "before_success": bool(trial["success"]), "before_tilt_deg": trial.get("tilt_deg")}
    raw = lift_test(rec.mesh_path, grasps, urdfs, cfg.lift, mass=mass)
    row.update({"raw_outcome": raw.outcome, "raw_success": raw.success,
                "raw_start_penetration_mm": 1000 * raw.start_penetration,
                "raw_start_ground_penetration_mm": 1000 * raw.start_ground_penetration})

    def seat(g):
        return seat_grasps(rec.mesh_path, g, urdfs, cfg.lift, mass=mass, cfg=cfg.seat)[0]

    seated = seat(grasps)
    res = lift_test(rec.mesh_path, seated, urdfs, cfg.lift, mass=mass)
    mm = lambda v: None if v is None else 1000.0 * v   # noqa: E731
    row.update({"success": res.success, "outcome": res.outcome, "push_ok": res.push_ok,
                "lift_height": res.lift_height, "tilt_deg": res.tilt_deg, "yaw_deg": res.yaw_deg,
                "start_penetration_mm": mm(res.start_penetration),
                "start_ground_penetration_mm": mm(res.start_ground_penetration),
                "start_hand_penetration_mm": mm(res.start_hand_penetration),
                "grip_peak_over_weight": res.grip_peak_over_weight, "grip_hold_over_weight": res.grip_hold_over_weight,
                "release_slip_mm": mm(res.release_slip), "release_turn_deg": res.release_turn_deg,
                "joints_at_limit": res.joints_at_limit, "sim_s": res.timings["total_s"]})
    if repeats:
        reps = repeat_lifts(rec.mesh_path, seated, urdfs, cfg.lift, mass=mass, grips=None, n=repeats,
                            max_shift=cfg.lift_jitter_m, max_turn_deg=cfg.lift_jitter_deg, seed=[cfg.seed, 1], seat=seat)
        row.update(repeat_fields(res, reps))
    row.update(cross_sim_lift(rec.mesh_path, seated, cfg.lift, mass=mass, single=res))
    return row


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", required=True, help="a grasp-trial cache folder of bigrasp run")
    ap.add_argument("--data", required=True, help="the dataset folder the run used")
    ap.add_argument("--out", required=True)
    ap.add_argument("--repeats", type=int, default=8)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--methods", default="single,ours")
    ap.add_argument("--limit", type=int, default=None, help="at most this many trials")
    ap.add_argument("--summary-only", action="store_true", help="only summarise an existing relift.csv")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.summary_only:
        summarise(pd.read_csv(out / "relift.csv").to_dict("records"), out)
        return
    methods = set(args.methods.split(","))
    folders = []
    for f in sorted(Path(args.cache).iterdir()):
        sim = f / "sim.json"
        if sim.is_file() and (f / "grasp.json").is_file() and json.loads(sim.read_text())["trial"]["method"] in methods:
            folders.append(str(f))
    done = pd.read_csv(out / "relift.csv").to_dict("records") if (out / "relift.csv").is_file() else []
    seen = {(r["object"], r["method"]) for r in done}
    folders = [f for f in folders if (json.loads((Path(f) / "sim.json").read_text())["trial"]["object"],
                                      json.loads((Path(f) / "sim.json").read_text())["trial"]["method"]) not in seen]
    folders = folders[: args.limit]
    hands = str(out / "_hands")
    from bigrasp.grasp.study import hand_urdfs
    hand_urdfs(hands)
    rows = list(done)      # a second call adds the trials the first did not find
    with ProcessPoolExecutor(args.workers) as pool:
        for k, row in enumerate(pool.map(relift, folders, [args.data] * len(folders), [args.repeats] * len(folders),
                                         [hands] * len(folders))):
            rows.append(row)
            print(f"{k + 1}/{len(folders)} new {row['method']} {row['object']}: raw {row['raw_outcome']}, "
                  f"seated {row['outcome']}, repeats {row.get('lift_rate')}, mujoco {row['mujoco_outcome']}", flush=True)
            pd.DataFrame(rows).to_csv(out / "relift.csv", index=False)
    summarise(rows, out)


def _count(s: pd.Series) -> int:
    return int(s.map(lambda v: v is True or v == 1.0 or v == "True").sum())


def summarise(rows: list[dict], out: Path) -> None:
    """``table1.csv`` (per method: lifted before, raw, seated, seated and disturbance-proof),
    ``table1_by_category.csv`` and ``metrics.json`` from the rows."""
    from bigrasp.reporting.lift_physics import lift_physics_metrics
    frame = pd.DataFrame(rows)
    cols = ["before_success", "raw_success", "success", "push_ok"]
    table = frame.groupby("method")[cols].agg(_count)
    table["n"] = frame.groupby("method").size()
    table.to_csv(out / "table1.csv")
    by_cat = frame.pivot_table(index="method", columns="category", values="success", aggfunc=_count)
    by_cat["n"] = frame.groupby("method").size()
    by_cat.to_csv(out / "table1_by_category.csv")
    outcomes = frame.groupby(["method", "outcome"]).size().unstack(fill_value=0)
    outcomes.to_csv(out / "outcomes.csv")
    metrics = lift_physics_metrics(frame.where(frame.notna(), None).to_dict("records"))
    (out / "metrics.json").write_text(json.dumps(metrics, indent=1))
    print(table.to_string(), by_cat.to_string(), outcomes.to_string(), json.dumps(metrics, indent=1), sep="\n\n")


if __name__ == "__main__":
    main()
