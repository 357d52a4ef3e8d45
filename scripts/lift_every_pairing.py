"""Lift every pairing of a grasp stage's candidates, to measure how well a choice metric picks.

The study lifts one grasp per object, the one its metric chooses (``grasp.study.select_by``), so a
run cannot say whether another metric would have chosen better. This script synthesises each
trial's candidates again exactly as the grasp stage did (the targets of its ``grasp.json``, the
study's defaults, seated on the collision shape), seats every pairing of them as a pair (up to
``--max-pairings``, in the choice's own order) and lifts each once under the study's lift test
(no push test). One JSON line per pairing goes to ``--out``: the lift's verdict with the forces
behind it, and each hand's seated contacts (points, inward normals, links, closing push), from
which any metric can be scored afterwards (``--analyse``).

    python scripts/lift_every_pairing.py --cache outputs/cache/grasp-trial --data data/default \\
        --split val --out pairings.jsonl
    python scripts/lift_every_pairing.py --analyse pairings.jsonl

The candidates can be made otherwise than the study makes them, to see what a change to the
synthesis would reach before a whole run: ``--top-k`` (candidates a hand), ``--weight TERM=VALUE``
(an energy weight) and ``--opt FIELD=VALUE`` (another number of ``grasp.study.opt``), both
repeatable; ``--fingertip-force`` changes the lifts alone. Measured results and what they say:
docs/grasp_synthesis.md.
"""
from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np


def _arr(v):
    return None if v is None else np.asarray(v, float).tolist()


def _hand_fields(g) -> dict:
    from bigrasp.sim.placement import thumb_opposed
    return {"side": g.side, "family": g.family, "energy": float(g.energy), "penetration": float(g.penetration),
            "thumb_opposed": thumb_opposed(g), "points": _arr(g.contact_points), "normals": _arr(g.contact_normals),
            "links": None if g.contact_links is None else list(g.contact_links),
            "push": None if g.contact_push is None else [None if not np.isfinite(x) else float(x)
                                                          for x in np.asarray(g.contact_push, float)]}


def lift_pairings(folder: str, data: str, hands: str, max_pairings: int, top_k: int | None = None,
                  fingertip_force: float | None = None, weights: dict | None = None, opt: dict | None = None
                  ) -> list[dict]:
    import torch
    torch.set_num_threads(1)
    from dataclasses import replace

    from bigrasp.datasets import load_dataset
    from bigrasp.grasp.masses import object_mass
    from scipy.spatial import cKDTree

    from bigrasp.grasp.agreement import grasp_q1
    from bigrasp.grasp.study import (GraspStudyConfig, _opt_contacts, candidate_seating, hand_urdfs,
                                     pairing_grip, ranked_pairings, synthesise)
    from bigrasp.sim.lift import lift_test
    from bigrasp.sim.placement import seat_grasps

    folder = Path(folder)
    trial = json.loads((folder / "sim.json").read_text())["trial"]
    hands_json = json.loads((folder / "grasp.json").read_text())["hands"]
    rec = load_dataset(data).record(trial["object"])
    cfg = GraspStudyConfig()
    if top_k is not None:
        cfg = replace(cfg, opt=replace(cfg.opt, top_k=top_k))
    if weights:
        cfg = replace(cfg, opt=replace(cfg.opt, weights=replace(cfg.opt.weights, **weights)))
    if opt:
        cfg = replace(cfg, opt=replace(cfg.opt, **opt))
    urdfs = hand_urdfs(hands)
    mass, _ = object_mass(rec.mesh_path, rec.category, cfg.masses, cfg.ycb_sources)
    targets = {side: np.asarray(h["targets"], float) for side, h in hands_json.items()}
    seat = candidate_seating(rec.mesh_path, urdfs, cfg, mass=mass)
    grasps, _, _, per_hand = synthesise(rec, targets.get("left"), targets["right"], cfg, seat)
    lift = replace(cfg.lift, push_test=False)
    if fingertip_force is not None:     # the lifts only: the synthesis and its seating stay the study's
        lift = replace(lift, fingertip_force=fingertip_force)
    rows, tree = [], cKDTree(np.asarray(rec.points, float))
    for rank, combo in enumerate(ranked_pairings(per_hand, rec, cfg)[:max_pairings]):
        seated, info = seat_grasps(rec.mesh_path, combo, urdfs, cfg.lift, mass=mass, cfg=cfg.seat)
        res = lift_test(rec.mesh_path, seated, urdfs, lift, mass=mass)
        rows.append({"object": rec.id, "category": rec.category, "method": trial["method"], "rank": rank,
                     "trial_success": bool(trial["success"]), "mass": mass,
                     "center": np.asarray(rec.center, float).tolist(),
                     "chosen": [id(g) for g in combo] == [id(g) for g in grasps],
                     "grip": pairing_grip(list(combo), rec, cfg),
                     "q1": grasp_q1(_opt_contacts(list(combo), targets), rec, cfg.q1, tree, cfg.q1_contacts_per_hand),
                     "success": bool(res.success),
                     "outcome": res.outcome, "tilt_deg": res.tilt_deg, "lift_height": res.lift_height,
                     "held_support": res.held_support_over_weight, "press": res.press_over_weight,
                     "seat_depth_mm": max((v["depth_mm"] for v in info.values()), default=0.0),
                     "hands": [_hand_fields(g) for g in combo]})
    return rows


def _by_object(rows: list[dict]) -> list[list[dict]]:
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["method"], r["object"]), []).append(r)
    return list(groups.values())


def choice_rate(rows: list[dict], score) -> tuple[int, int]:
    """(objects whose highest-scoring pairing lifts, objects); ties go to the earlier rank."""
    won = [bool(max(rs, key=lambda r: (score(r), -r["rank"]))["success"]) for rs in _by_object(rows)]
    return sum(won), len(won)


def within_object_auc(rows: list[dict], score) -> tuple[float, int]:
    """The Mann-Whitney AUC of ``score`` for the lift among one object's pairings, averaged over
    the objects that have both lifting and failing pairings (and their number)."""
    aucs = []
    for rs in _by_object(rows):
        pos = [score(r) for r in rs if r["success"]]
        neg = [score(r) for r in rs if not r["success"]]
        if pos and neg:
            aucs.append(sum((a > b) + 0.5 * (a == b) for a in pos for b in neg) / (len(pos) * len(neg)))
    return (float(np.mean(aucs)) if aucs else float("nan")), len(aucs)


def pooled_contacts(r: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The seated contacts of a pairing's hands: points (k, 3), inward normals (k, 3), closing push (k,)."""
    pts, nrm, push = [], [], []
    for h in r["hands"]:
        if not h["points"]:
            continue
        pts.append(np.asarray(h["points"], float).reshape(-1, 3))
        nrm.append(np.asarray(h["normals"], float).reshape(-1, 3))
        push.append(np.array([np.nan if x is None else x for x in (h["push"] or [None] * len(pts[-1]))], float))
    if not pts:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
    return np.concatenate(pts), np.concatenate(nrm), np.concatenate(push)


def squeeze_grip(points, normals, push, center, *, active_min=0.25, allowance=1.0, mu=0.5, n_edges=8,
                 tilt_deg=15.0) -> float:
    """The grip LP of ``bigrasp.grasp.wrench_lp`` (object weights; inf: cannot hold) with one more
    row: the passive contacts (the palm, NaN push, and links whose closing does not press them on,
    push <= ``active_min``) press in all at most what the active ones press plus ``allowance``
    weights. A squeeze with no finger motor behind it is only a preload (two palms clamping a box
    cannot hold it; a palm under it can)."""
    from scipy.optimize import linprog

    from bigrasp.grasp.wrench_lp import contact_wrenches, lift_loads
    if len(points) == 0:
        return float("inf")
    wrench, per_contact = contact_wrenches(points, normals, center, mu=mu, n_edges=n_edges)
    k, km = per_contact.shape
    active = np.nan_to_num(push, nan=-2.0) > active_min
    squeeze = np.where(active, -1.0, 1.0) @ per_contact            # passive - active normal force
    A_ub = np.concatenate([np.concatenate([per_contact, -np.ones((k, 1))], axis=1),   # each <= t
                           np.append(squeeze, 0.0)[None]])                              # <= allowance
    b_ub = np.append(np.zeros(k), allowance)
    A_eq = np.concatenate([wrench, np.zeros((6, 1))], axis=1)
    cost = np.append(np.zeros(km), 1.0)
    worst = 0.0
    for load in lift_loads(tilt_deg):
        res = linprog(cost, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=load, bounds=(0, None), method="highs")
        worst = max(worst, float(res.x[-1]) if res.status == 0 else float("inf"))
        if not np.isfinite(worst):
            break
    return worst


def _chains(r: dict) -> list[str]:
    """Per pooled contact (``pooled_contacts``' order), its hand and chain: ``right:index``, ``left:palm``."""
    out = []
    for h in r["hands"]:
        k = len(h["points"] or [])
        out += [f"{h['side']}:{str(link).split('_')[1]}" for link in (h["links"] or ["?_?"] * k)]
    return out


def motor_balance(r: dict, *, fingertip_force: float = 8.0, arm_force: float = 100.0, equal: bool = True,
                  mu: float = 0.5, n_edges: int = 8, tilt_deg: float = 15.0) -> float:
    """How much of the weight's wrench a pairing's seated contacts leave unbalanced when each finger
    chain presses as the lift test's motors make it: its contacts whose closing presses them on
    (push > 0) push in all exactly ``fingertip_force`` (at most, with ``equal`` False), those that
    closing draws off carry nothing, and the palms press in all at most ``arm_force`` (the arm's
    bound). The least L1 residual of the balance, in weights, worst over the vertical and four
    tilted loads (``wrench_lp.unbalanced_weight``'s measure); 0 where the motors can hold the object."""
    from scipy.optimize import linprog

    from bigrasp.grasp.wrench_lp import contact_wrenches, lift_loads
    p, n, push = pooled_contacts(r)
    links = _chains(r)
    if len(p) == 0:
        return float("inf")
    weight = r["mass"] * 9.81
    wrench, per_contact = contact_wrenches(p, n, np.asarray(r["center"], float), mu=mu, n_edges=n_edges)
    km = per_contact.shape[1]
    palm = np.array([link.endswith(":palm") for link in links])
    active = ~palm & (np.nan_to_num(push, nan=-1.0) > 0.0)
    pad = np.zeros(12)
    eq_rows, eq_b, ub_rows, ub_b = [np.concatenate([wrench, np.eye(6), -np.eye(6)], axis=1)], [], [], []
    for chain in sorted({link for link, a in zip(links, active) if a}):
        row = np.concatenate([np.array([link == chain and a for link, a in zip(links, active)], float) @ per_contact,
                              pad])[None]
        (eq_rows if equal else ub_rows).append(row)
        (eq_b if equal else ub_b).append(fingertip_force / weight)
    for i in np.flatnonzero(~palm & ~active):
        eq_rows.append(np.concatenate([per_contact[i], pad])[None])
        eq_b.append(0.0)
    if palm.any():
        ub_rows.append(np.concatenate([palm.astype(float) @ per_contact, pad])[None])
        ub_b.append(arm_force / weight)
    cost = np.concatenate([np.zeros(km), np.ones(12)])
    worst = 0.0
    for load in lift_loads(tilt_deg):
        res = linprog(cost, A_ub=np.concatenate(ub_rows) if ub_rows else None, b_ub=ub_b or None,
                      A_eq=np.concatenate(eq_rows), b_eq=np.concatenate([load, eq_b]), bounds=(0, None),
                      method="highs")
        worst = max(worst, float(res.fun) if res.status == 0 else float("inf"))
    return worst


def chain_out_grip(r: dict, *, mu: float = 0.5, n_edges: int = 8, tilt_deg: float = 15.0) -> float:
    """The grip LP of the pooled contacts with the worst finger chain left out (the thumbs never):
    whether the grasp still holds when one finger's contacts are lost."""
    from bigrasp.grasp.wrench_lp import required_grip
    p, n, _ = pooled_contacts(r)
    links = np.array(_chains(r))
    fingers = sorted({link for link in links if link.split(":")[1] not in ("thumb", "palm")})
    if len(p) == 0:
        return float("inf")
    return max([required_grip(p[links != c], n[links != c], np.asarray(r["center"], float), mu=mu, n_edges=n_edges,
                              tilt_deg=tilt_deg, stop_above=50.0) for c in fingers] or [float("inf")])


def _deep(r: dict) -> bool:
    """Whether a hand of the pairing lies more than 2 mm deep (the study's choice ranks it last)."""
    return any(h["penetration"] is not None and h["penetration"] > 0.002 for h in r["hands"])


def _lp_score(fn):
    """A metric from a grip LP over the pooled contacts: minus its value, cached per row; inf (the
    lowest) where it cannot hold or, as in the study's choice, a hand lies more than 2 mm deep."""
    def score(r):
        key = f"_score_{id(fn)}"
        if key not in r:
            p, n, u = pooled_contacts(r)
            deep = _deep(r)
            v = fn(p, n, u, np.asarray(r["center"], float)) if len(p) and not deep else float("inf")
            r[key] = -v if np.isfinite(v) else -1e9
        return r[key]
    return score


FORCE_CLOSURE_GRIP = 4.0   # GraspStudyConfig().force_closure_grip


def _tiered(score):
    """A single hand's candidates in the study's ``choice_tiers`` order, then ``score``: those in
    force closure (Q1 > 0 and a grip of at most ``FORCE_CLOSURE_GRIP`` weights, the study's
    ``force_closure_single``) first, the thumb-opposed first within each."""
    def key(r):
        if len(r["hands"]) > 1:
            return (True, True, score(r))
        closure = r.get("q1", 0.0) > 0 and r.get("grip", float("inf")) <= FORCE_CLOSURE_GRIP
        return (bool(closure), all(bool(h["thumb_opposed"]) for h in r["hands"]), score(r))
    return key


def _grip_variant(**kw):
    from bigrasp.grasp.wrench_lp import required_grip
    return _tiered(_lp_score(lambda p, n, u, c: required_grip(p, n, c, **kw)))


def metrics() -> dict:
    """The metrics ``--analyse`` scores: the study's own order, its grip LP with other friction and
    tilt, the squeeze-limited LP, the motors' balance, the grip with a finger lost, and the plain counts."""
    out = {"the study's choice (rank)": lambda r: -r["rank"],
           "grip, mu 0.5, tilt 15 (as the study)": _grip_variant(mu=0.5, tilt_deg=15.0),
           "grip, mu 0.8": _grip_variant(mu=0.8, tilt_deg=15.0),
           "grip, mu 0.3": _grip_variant(mu=0.3, tilt_deg=15.0),
           "grip, vertical weight only": _grip_variant(mu=0.5, tilt_deg=0.0),
           "grip, tilt 30": _grip_variant(mu=0.5, tilt_deg=30.0)}
    for a in (0.5, 1.0, 2.0):
        out[f"squeeze-limited grip, allowance {a}"] = _tiered(_lp_score(
            lambda p, n, u, c, a=a: squeeze_grip(p, n, u, c, allowance=a)))
    grip = _grip_variant(mu=0.5, tilt_deg=15.0)
    from bigrasp.grasp.wrench_lp import unbalanced_weight
    for mu in (0.5, 0.8):    # mu 0.5: the study's choice (grasp.study.rank_unholdable)
        left = _lp_score(lambda p, n, u, c, mu=mu: unbalanced_weight(p, n, c, mu=mu))
        out[f"grip, then the unbalanced weight (mu {mu})"] = lambda r, left=left: (*grip(r), left(r))
    for label, kw in (("exactly", {}), ("at most", {"equal": False})):
        out[f"motor balance, each finger {label} its 8 N"] = _tiered(
            lambda r, kw=kw: (-(1e9 if _deep(r) else motor_balance(r, **kw)), -r["rank"]))
    out["grip with the worst finger left out, then grip"] = lambda r: (
        *_tiered(lambda r: -(1e9 if _deep(r) else min(chain_out_grip(r), 1e9)))(r), grip(r)[-1])
    out["contacts"] = lambda r: sum(len(h["points"] or []) for h in r["hands"])
    out["-energy"] = lambda r: -sum(h["energy"] for h in r["hands"])
    return out


def analyse(path: str) -> None:
    rows = [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]
    for method in sorted({r["method"] for r in rows}):
        mine = [r for r in rows if r["method"] == method]
        groups = _by_object(mine)
        reach = sum(any(r["success"] for r in rs) for rs in groups)
        own = sum(rs[0]["trial_success"] for rs in groups)
        print(f"{method}: {len(groups)} objects, {len(mine)} pairings, {sum(r['success'] for r in mine)} lift; "
              f"{reach} objects have a pairing that lifts; the study's trial lifted {own}")
        for name, score in metrics().items():
            won, n = choice_rate(mine, score)
            auc, k = within_object_auc(mine, score)
            print(f"  choice by {name:<40} {won:>3}/{n}   within-object AUC {auc:.3f} ({k} objects)")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", help="a grasp-trial cache folder of bigrasp run")
    ap.add_argument("--data", help="the dataset folder the run used")
    ap.add_argument("--split", default=None, help="only trials of objects in this split (val, test)")
    ap.add_argument("--methods", default="single,ours")
    ap.add_argument("--objects", default=None, help="only these objects' trials (comma-separated ids)")
    ap.add_argument("--hands", default="outputs/cache/grasp-trial/_hands", help="the hand URDF folder")
    ap.add_argument("--max-pairings", type=int, default=24)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--top-k", type=int, default=None, help="candidates per hand (grasp.study.opt.top_k)")
    ap.add_argument("--weight", action="append", default=[], metavar="TERM=VALUE",
                    help="an energy weight of the synthesis (grasp.study.opt.weights), repeatable")
    ap.add_argument("--opt", action="append", default=[], metavar="FIELD=VALUE",
                    help="a number of the synthesis' settings (grasp.study.opt, e.g. n_init=128), repeatable")
    ap.add_argument("--fingertip-force", type=float, default=None,
                    help="N a digit in the lifts (grasp.study.lift.fingertip_force); the candidates stay the study's")
    ap.add_argument("--out")
    ap.add_argument("--analyse", help="a JSON-lines file this script wrote: score the metrics on it")
    a = ap.parse_args(argv)
    if a.analyse:
        if not Path(a.analyse).is_file():
            ap.error(f"--analyse {a.analyse}: no such file")
        return analyse(a.analyse)
    missing = [flag for flag, v in (("--cache", a.cache), ("--data", a.data), ("--out", a.out)) if not v]
    if missing:
        ap.error(f"{', '.join(missing)} required (or --analyse FILE)")
    if not Path(a.cache).is_dir():
        ap.error(f"--cache {a.cache}: not a folder (a grasp-trial cache of bigrasp run)")
    from bigrasp.grasp.problem import GraspEnergyWeights
    terms = set(GraspEnergyWeights.__dataclass_fields__)
    for w in a.weight:
        name, eq, value = w.partition("=")
        if not eq or name not in terms:
            ap.error(f"--weight {w!r}: expected TERM=VALUE with TERM one of {', '.join(sorted(terms))}")
    from bigrasp.grasp.problem import GraspOptConfig
    numeric = {k for k, f in GraspOptConfig.__dataclass_fields__.items() if f.type in ("int", "float", "bool")}
    for o in a.opt:
        name, eq, value = o.partition("=")
        if not eq or name not in numeric:
            ap.error(f"--opt {o!r}: expected FIELD=VALUE with FIELD one of {', '.join(sorted(numeric))}")
    from bigrasp.datasets import load_dataset
    ds = load_dataset(a.data)
    methods = set(a.methods.split(","))
    keep = set(ds.ids(a.split)) if a.split else None
    if a.objects:
        wanted = {o.strip() for o in a.objects.split(",") if o.strip()}
        unknown = sorted(wanted - set(ds.ids(a.split) if a.split else ds.ids()))
        if unknown:
            ap.error(f"--objects: not in the dataset{' split ' + a.split if a.split else ''}: {', '.join(unknown)}")
        keep = wanted
    folders = []
    for f in sorted(Path(a.cache).iterdir()):
        sim = f / "sim.json"
        if not sim.is_file():
            continue
        trial = json.loads(sim.read_text())["trial"]
        if trial["method"] in methods and (keep is None or trial["object"] in keep):
            folders.append(str(f))
    print(f"{len(folders)} trials")
    try:
        weights = {k: float(v) for k, v in (w.split("=", 1) for w in a.weight)}
        kinds = {k: f.type for k, f in GraspOptConfig.__dataclass_fields__.items()}
        opt = {k: (v.lower() in ("1", "true") if kinds[k] == "bool" else int(v) if kinds[k] == "int" else float(v))
               for k, v in (o.split("=", 1) for o in a.opt)}
    except ValueError as e:
        ap.error(f"--weight/--opt: {e}")
    out = Path(a.out)
    with ProcessPoolExecutor(a.workers) as pool, out.open("w") as fh:
        futures = [pool.submit(lift_pairings, f, a.data, a.hands, a.max_pairings, a.top_k,
                               a.fingertip_force, weights, opt) for f in folders]
        for i, fut in enumerate(futures):
            rows = fut.result()
            for r in rows:
                fh.write(json.dumps(r, default=float) + "\n")
            fh.flush()
            print(f"{i + 1}/{len(folders)} {rows[0]['method']} {rows[0]['object']}: "
                  f"{sum(r['success'] for r in rows)}/{len(rows)} lift, rank 0 {rows[0]['success']}", flush=True)


if __name__ == "__main__":
    main()
