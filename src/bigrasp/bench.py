"""`bigrasp bench`: the performance figures of the method's stages as one JSON-ready dict.

Every number is measured on this machine when ``run_bench`` runs (best wall time of
``repeats`` calls after ``warmup``); a stage that cannot run reports ``None`` and an ``errors``
entry. Targets (issues 3-5) are checked in ``targets``. Timings do not depend on trained
weights, so the model set is a freshly initialised one of the paper's widths.
"""
from __future__ import annotations

import math
import os
import platform
import sys
import tempfile
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch

from .bench_core import matmul_gflops, peak_rss_during
from .bench_fixtures import (Fixtures, load_and_sample, paper_model_set,
                             synthetic_bimanual_object)
from .configs import from_mapping

SECTIONS = ("matmul", "bspn_train", "sspn_map", "predict", "grasp_opt_hand",
            "grasp_opt_bimanual", "sim_lift")
# key -> (comparison, target): "<=" a time/memory budget, ">=" an efficiency floor
TARGETS: dict[str, tuple[str, float]] = {
    "bspn_train_efficiency": (">=", 0.5),
    "sspn_map_s": ("<=", 1.5),
    "predict_s": ("<=", 3.0),
    "predict_peak_mib": ("<=", 2048.0),
    "grasp_opt_hand_s": ("<=", 5.0),
    "grasp_opt_bimanual_s": ("<=", 10.0),
    "sim_lift_s": ("<=", 2.0),
}
VALUE_KEYS = ("matmul_gflops", "bspn_train_step_s", "bspn_train_efficiency", "sspn_map_s",
              "predict_s", "predict_peak_mib", "grasp_opt_hand_s", "grasp_opt_hand_first_batch_s",
              "grasp_opt_bimanual_s", "sim_lift_s")


@dataclass
class BenchConfig:
    """``bench.*`` options. ``only`` empty = every section of :data:`SECTIONS`."""

    only: tuple[str, ...] = ()
    repeats: int = 3
    warmup: int = 1
    n_points: int = 5000          # points per object (BSPN step, SSPN map, predict)
    batch_size: int = 8           # BSPN training batch
    matmul_n: int = 2048
    predict_category: str = "mug"
    grasp_category: str = "pot"   # a two-handed object for the grasp/lift stages
    seed: int = 0

    def validate(self) -> None:
        bad = [s for s in self.only if s not in SECTIONS]
        if bad:
            raise ValueError(f"bench.only: unknown section {bad[0]!r}; known: {', '.join(SECTIONS)}")
        if self.repeats < 1 or self.warmup < 0 or self.n_points < 16 or self.batch_size < 1:
            raise ValueError("bench: need repeats >= 1, warmup >= 0, n_points >= 16, batch_size >= 1")
        if self.matmul_n < 1 or self.seed < 0:
            raise ValueError(f"bench.matmul_n must be >= 1 and bench.seed >= 0, got {self.matmul_n} and {self.seed}")


def evaluate_targets(values: dict) -> dict[str, dict]:
    """key -> {target, comparison, value, met}; a missing or non-finite value is not met."""
    out = {}
    for key, (cmp, target) in TARGETS.items():
        v = values.get(key)
        ok = v is not None and math.isfinite(v)
        met = ok and (v <= target if cmp == "<=" else v >= target)
        out[key] = {"target": target, "comparison": cmp, "value": v, "met": bool(met)}
    return out


def machine_info() -> dict:
    """Cores, threads, versions and the 1-minute load average (a load above ``cpu_count`` means
    other processes shared the cores and the timings are pessimistic)."""
    return {"cpu_count": os.cpu_count(), "torch_threads": torch.get_num_threads(),
            "load_avg_1m": os.getloadavg()[0],
            "torch_version": torch.__version__, "python": platform.python_version(),
            "processor": platform.processor() or platform.machine()}


def _log(msg: str) -> None:
    print(f"bench: {msg}", file=sys.stderr, flush=True)


def best_wall_cpu(fn: Callable[[], object], repeats: int, warmup: int) -> tuple[float, float]:
    """(best wall seconds, process CPU seconds of that call) over ``repeats`` after ``warmup``.
    On a shared machine the CPU time of a single-threaded stage estimates its unloaded wall time."""
    for _ in range(warmup):
        fn()
    best = (float("inf"), float("nan"))
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        fn()
        w, c = time.perf_counter() - w0, time.process_time() - c0
        best = min(best, (w, c))
    return best


# ----------------------------------------------------------------------------- sections

def bench_matmul(cfg: BenchConfig, fx: Fixtures) -> dict:
    return {"matmul_gflops": matmul_gflops(cfg.matmul_n, repeats=max(cfg.repeats, 3))}


def bspn_train_step_fn(cfg: BenchConfig) -> Callable[[], float]:
    """One full BSPN training step (forward, Eqs. 3-8 via ``bspn_loss_terms``, backward, Adam) on
    ``batch_size`` synthetic labelled objects of ``n_points`` at the paper's widths."""
    from .training.bspn_trainer import BSPNTrainConfig, build_bspn, bspn_loss_terms
    from .training.correspondence import build_correspondences, pack_correspondences
    tcfg = BSPNTrainConfig(n_points=cfg.n_points, batch_size=cfg.batch_size)
    objs = [synthetic_bimanual_object(cfg.seed + i, cfg.n_points) for i in range(cfg.batch_size)]
    points = torch.from_numpy(np.stack([p for p, _ in objs]))            # (B, N, 3)
    labels = torch.from_numpy(np.stack([lab for _, lab in objs]))        # (B, N)
    s = torch.where(labels == 1, 0.9, 0.1).float()                       # (B, N) single-hand S
    packed = pack_correspondences([build_correspondences(lab, max_per_point=tcfg.gt_per_point, seed=i)
                                   for i, (_, lab) in enumerate(objs)])
    model = build_bspn(tcfg).train()
    opt = torch.optim.Adam(model.parameters(), lr=tcfg.lr)

    def step() -> float:
        terms = bspn_loss_terms(model(points, s), points, labels, s, packed, tcfg, "base")
        opt.zero_grad(set_to_none=True)
        terms["total"].backward()
        opt.step()
        return float(terms["total"].detach())
    return step


def bench_bspn_train(cfg: BenchConfig, fx: Fixtures) -> dict:
    from .nets.bspn import bspn_flops_per_step
    step = bspn_train_step_fn(cfg)
    t, cpu = best_wall_cpu(step, cfg.repeats, cfg.warmup)
    gflops = bspn_flops_per_step(cfg.n_points, cfg.batch_size) / t / 1e9
    return {"bspn_train_step_s": t, "bspn_train_gflops": gflops, "cpu_s": {"bspn_train_step_s": cpu}}


def bench_sspn_map(cfg: BenchConfig, fx: Fixtures) -> dict:
    from .nets.sspn import SSPN, sspn_saliency_map
    from .training.sspn_trainer import SSPNConfig
    points, normals = fx.normalised_cloud()
    torch.manual_seed(cfg.seed)
    model = SSPN(SSPNConfig().arch()).eval()
    t, cpu = best_wall_cpu(lambda: sspn_saliency_map(model, points, normals), cfg.repeats, cfg.warmup)
    return {"sspn_map_s": t, "cpu_s": {"sspn_map_s": cpu}}


def predict_models(folder: Path, tracking_cfg: dict | None = None) -> tuple[object, str]:
    """The model set ``bigrasp predict`` would use (the registered champion) and what it is; a
    freshly initialised one at the paper's widths when no champion is registered (said so in
    ``predict_model``: the time of the networks does not depend on their weights, the refinement's
    does, see ``bench_predict``)."""
    from . import tracking
    from .model_set import ModelSet
    t = tracking_cfg or {}
    tracking.configure(t.get("uri"), t.get("root"))
    version = tracking.champion_version()
    if version is None:
        return paper_model_set(), "untrained, the paper's widths (no champion is registered: run `bigrasp run`)"
    local = tracking.download_model_set(version, folder / f"champion-v{version}")
    return ModelSet.load(local), f"champion, version {version}"


def bench_predict(cfg: BenchConfig, fx: Fixtures) -> dict:
    """Mesh file -> contacts as ``bigrasp predict`` runs it: load + repair, sample, frame, then
    ``predict_object`` with the champion (``predict_models``). Where BCPN labels no right hand
    (an untrained set does), ``predict_object`` skips refinement; so that the time still contains
    a refinement, it is then run (and timed) on substitute labels (right = x > 0.3)."""
    from .inference import predict_object
    from .objects.frame import frame_from_mesh
    (models, which), path = predict_models(fx.folder, fx.tracking), fx.predict_mesh_path()
    stages: dict = {}

    def run():
        t0 = time.perf_counter()
        mesh, points, normals = load_and_sample(path, cfg)
        t1 = time.perf_counter()
        frame = frame_from_mesh(mesh, points)
        p = frame.to_normalised(points).astype(np.float32)
        t2 = time.perf_counter()
        pred = predict_object(models, p, normals, scale=frame.scale)
        stages.clear()
        stages.update({"load_repair_sample": t1 - t0, "frame": t2 - t1, **pred.timings})
        stages["refinement_ran"] = pred.refine is not None
        if pred.refine is None:
            stages.update(_substitute_refinement(models, p, pred.b))
        return pred
    t, cpu = best_wall_cpu(run, cfg.repeats, cfg.warmup)
    best_stages = dict(stages)
    peak, _, _ = peak_rss_during(run)
    return {"predict_s": t, "predict_peak_mib": peak, "predict_stages": best_stages, "predict_model": which,
            "cpu_s": {"predict_s": cpu}}


def _substitute_refinement(models, points: np.ndarray, b: np.ndarray) -> dict:
    from .refinement import refine_saliency
    labels = np.where(points[:, 0] > 0.3, 1, 0)
    t0 = time.perf_counter()
    res = refine_saliency(points, b, labels, models.config.refine)
    return {"refine_substitute": time.perf_counter() - t0, "refine_substitute_iters": res.iterations}


def _synthesis(fx: Fixtures, bimanual: bool, first_batch: bool = False):
    """One grasp synthesis exactly as ``bigrasp run`` runs it (``grasp.study.synthesise``: the
    study's optimiser on the candidate batch, the pinch family, every candidate seated on the
    simulator's collision shape, the choice among the pairings). The decomposition is cached per
    mesh, as in a run: the warm-up call builds it."""
    from types import SimpleNamespace

    from .grasp.study import GraspStudyConfig, candidate_seating, hand_urdfs, synthesise
    g, study = fx.grasp_object(), GraspStudyConfig()
    if first_batch:
        study = replace(study, opposed_retries=0, grip_retries=0)
    # a record's fields as the choice reads them (``scale``: the radius of the farthest sample, Q1's torques)
    scale = float(np.linalg.norm(np.asarray(g["points"]) - np.asarray(g["com"]), axis=1).max())
    rec = SimpleNamespace(points=g["points"], normals=g["normals"], center=g["com"], scale=scale,
                          mesh_path=str(g["path"]))
    lift = replace(study.lift, object=replace(study.lift.object, cache_dir=str(fx.folder / "decomposition")))
    seat = candidate_seating(rec.mesh_path, hand_urdfs(fx.folder / "_hands"), study, lift=lift)
    return lambda: synthesise(rec, g["left"] if bimanual else None, g["right"], study, seat)


def bench_grasp_hand(cfg: BenchConfig, fx: Fixtures) -> dict:
    t, cpu = best_wall_cpu(_synthesis(fx, False), cfg.repeats, cfg.warmup)
    first, first_cpu = best_wall_cpu(_synthesis(fx, False, first_batch=True), cfg.repeats, 0)
    return {"grasp_opt_hand_s": t, "grasp_opt_hand_first_batch_s": first,
            "cpu_s": {"grasp_opt_hand_s": cpu, "grasp_opt_hand_first_batch_s": first_cpu}}


def bench_grasp_bimanual(cfg: BenchConfig, fx: Fixtures) -> dict:
    t, cpu = best_wall_cpu(_synthesis(fx, True), cfg.repeats, cfg.warmup)
    return {"grasp_opt_bimanual_s": t, "cpu_s": {"grasp_opt_bimanual_s": cpu}}


def bench_sim_lift(cfg: BenchConfig, fx: Fixtures) -> dict:
    """One two-hand ``lift_test`` exactly as the grasp study runs it (``GraspStudyConfig().lift``,
    the disturbance test included), on the fixture's grasps seated as the study seats them (not
    timed). The convex decomposition is cached per mesh by design, so the first (cold) call is
    reported separately from the best warm one."""
    from .grasp.study import GraspStudyConfig
    from .hands.model import build_hand
    from .hands.urdf import write_urdf
    from .sim.lift import lift_test
    from .sim.placement import seat_grasps
    g, (gl, gr, _) = fx.grasp_object(), fx.bimanual_grasps()
    urdfs = {s: write_urdf(build_hand(s), fx.folder / f"{s}.urdf") for s in ("left", "right")}
    study = GraspStudyConfig()
    lcfg = replace(study.lift, object=replace(study.lift.object, cache_dir=str(fx.folder / "decomposition")))
    t0 = time.perf_counter()
    seated = seat_grasps(g["path"], [gl, gr], urdfs, lcfg, cfg=study.seat)[0]
    result = {}

    def run():
        result["r"] = lift_test(g["path"], seated, urdfs, lcfg)
    run()
    cold = time.perf_counter() - t0
    t, cpu = best_wall_cpu(run, cfg.repeats, 0)
    r = result["r"]
    return {"sim_lift_s": t, "cpu_s": {"sim_lift_s": cpu}, "sim_lift_cold_s": cold, "sim_lift_success": bool(r.success),
            "sim_lift_outcome": r.outcome, "sim_lift_steps": int(r.n_steps)}


BENCHES: dict[str, Callable[[BenchConfig, Fixtures], dict]] = {
    "matmul": bench_matmul, "bspn_train": bench_bspn_train, "sspn_map": bench_sspn_map,
    "predict": bench_predict, "grasp_opt_hand": bench_grasp_hand,
    "grasp_opt_bimanual": bench_grasp_bimanual, "sim_lift": bench_sim_lift,
}


# ----------------------------------------------------------------------------- driver

def selected_sections(cfg: BenchConfig) -> list[str]:
    """The sections to run, in :data:`SECTIONS` order; the BSPN efficiency needs the matmul rate."""
    chosen = set(cfg.only or SECTIONS)
    if "bspn_train" in chosen:
        chosen.add("matmul")
    return [s for s in SECTIONS if s in chosen]


def _run_section(name: str, cfg: BenchConfig, fx: Fixtures, out: dict, errors: list) -> None:
    _log(f"{name} ...")
    t0 = time.perf_counter()
    try:
        res = BENCHES[name](cfg, fx)
        out["cpu_s"].update(res.pop("cpu_s", {}))
        out.update(res)
        _log(f"{name} done in {time.perf_counter() - t0:.1f} s")
    except Exception as exc:  # noqa: BLE001 - a failed stage is reported, the others still run
        errors.append({"source": name, "reason": f"{type(exc).__name__}: {exc}"})
        _log(f"{name} FAILED: {type(exc).__name__}: {exc}\n{traceback.format_exc(limit=3)}")


def run_bench(cfg: dict) -> dict:
    """The resolved config dict -> the bench report (JSON-serialisable). Options: ``cfg['bench']``."""
    bcfg = from_mapping(BenchConfig, (cfg or {}).get("bench") or {}, "bench")
    out: dict = {k: None for k in VALUE_KEYS}
    out["cpu_s"] = {}   # process CPU seconds of each best call (see best_wall_cpu)
    errors: list[dict] = []
    sections = selected_sections(bcfg)
    load_start = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="bigrasp_bench_") as tmp:
        fx = Fixtures(bcfg, Path(tmp), (cfg or {}).get("tracking"))
        for name in sections:
            _run_section(name, bcfg, fx, out, errors)
    if out["bspn_train_step_s"] is not None and out["matmul_gflops"]:
        out["bspn_train_efficiency"] = out.pop("bspn_train_gflops") / out["matmul_gflops"]
    out["targets"] = evaluate_targets(out)
    out["machine"] = {**machine_info(), "load_avg_1m_start": load_start}
    out["notes"] = _notes(bcfg)
    out["skipped"] = [s for s in SECTIONS if s not in sections]   # by bench.only
    out["errors"] = errors
    return out


def _notes(cfg: BenchConfig) -> dict:
    return {
        "models": "predict times the registered champion, as bigrasp predict runs it (predict_model says "
                  "which; with none registered, an untrained set at the paper's widths, with the "
                  "refinement timed on substitute labels: see predict_stages.refinement_ran)",
        "timing": f"best of {cfg.repeats} after {cfg.warmup} warm-up call(s); "
                  f"N={cfg.n_points}, BSPN batch {cfg.batch_size}",
        "bspn_train_efficiency": "bspn_flops_per_step(N, batch) / step time / matmul_gflops",
        "grasp_opt_hand_s": "one single-hand synthesis as bigrasp run runs it (grasp.study.synthesise: "
                            "candidate batch, pinch family, candidates seated on the collision shape, choice by "
                            "required grip), the fresh batches included where none of a batch's candidates has "
                            "its thumb opposed (grasp.study.opposed_retries) or the choice needs more grip "
                            "than its targets (grasp.study.grip_retries)",
        "grasp_opt_hand_first_batch_s": "the same synthesis without those fresh batches "
                                        "(opposed_retries=0, grip_retries=0): what a hand whose first "
                                        "batch has a thumb-opposed candidate that holds within its "
                                        "targets' grip costs; not a target",
        "grasp_opt_bimanual_s": "one two-hand synthesis as bigrasp run runs it (separate mode: both hands' "
                                "batches, their pinch families, the candidates seated and the choice among the "
                                "pairings)",
        "sim_lift_s": "the study's lift test on seated grasps, warm decomposition cache (decomposed once per mesh); sim_lift_cold_s includes the decomposition and the seating",
        "predict_s": "includes a refinement: when the untrained BCPN labels no right hand it runs "
                     "on substitute labels (right = x > 0.3); its steps are in "
                     "predict_stages.refine_substitute_iters",
        "cpu_s": "process CPU seconds of each best call; wall >> cpu of a single-threaded stage "
                 "(grasp, refinement) means other processes shared the cores (machine.load_avg_1m)",
    }
