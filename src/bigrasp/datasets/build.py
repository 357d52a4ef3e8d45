"""Running the per-object stages over a plan, in parallel, with progress and per-object errors.

A failing object (a broken user mesh) never stops the others: its error is returned as
``{id, source, reason}`` and the object is left out of later stages.
"""
from __future__ import annotations

import logging
import multiprocessing as mp
import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..records import ObjectRecord
from .plan import ObjectSpec
from .stages import _load, mesh_file, stage_file
from .store import write_manifest

log = logging.getLogger("bigrasp.data")
Progress = Callable[[str, int, int, str], None]


def _single_thread() -> None:
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"


def _call(fn, spec, args):
    try:
        return spec.id, fn(spec, *args), None
    except InputError as exc:
        return spec.id, None, _error(spec, exc.reason, exc.source)
    except MemoryError:
        return spec.id, None, _error(spec, "out of memory while processing")
    except Exception as exc:  # an unexpected failure of one object must not sink the others
        log.debug("stage failure on %s", spec.id, exc_info=True)
        return spec.id, None, _error(spec, f"{type(exc).__name__}: {exc}")


def _error(spec: ObjectSpec, reason: str, source: str | None = None) -> dict:
    return {"id": spec.id, "source": source or spec.source, "reason": reason}


def run_stage(name: str, fn: Callable, specs: Sequence[ObjectSpec], args: tuple = (),
              workers: int = 1, progress: Progress | None = None) -> tuple[dict, list[dict]]:
    """Apply ``fn(spec, *args)`` to every spec; returns ({id: result}, [{id, source, reason}, ...])."""
    results, errors, t0 = {}, [], time.perf_counter()
    total = len(specs)
    if workers <= 1 or total <= 1:
        for k, spec in enumerate(specs, 1):
            oid, res, err = _call(fn, spec, args)
            _collect(oid, res, err, results, errors)
            if progress:
                progress(name, k, total, oid)
    else:
        ctx = mp.get_context("fork")
        lost: list[ObjectSpec] = []
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_single_thread) as pool:
            futs = {pool.submit(_call, fn, spec, args): spec for spec in specs}
            for k, fut in enumerate(as_completed(futs), 1):
                try:
                    oid, res, err = fut.result()
                except BrokenProcessPool:      # a worker died (killed for memory, a native crash)
                    lost.append(futs[fut])
                    continue
                _collect(oid, res, err, results, errors)
                if progress:
                    progress(name, k, total, oid)
        for spec in lost:                      # each again in a process of its own, to find the culprit
            oid, res, err = _call_isolated(fn, spec, args, ctx)
            _collect(oid, res, err, results, errors)
    log.info("stage %s: %d objects in %.1f s (%d failed)", name, total, time.perf_counter() - t0, len(errors))
    return results, errors


def _call_isolated(fn: Callable, spec: ObjectSpec, args: tuple, ctx) -> tuple[str, object, dict | None]:
    """``_call`` in a one-worker pool of its own: a worker that dies costs only this object."""
    with ProcessPoolExecutor(max_workers=1, mp_context=ctx, initializer=_single_thread) as pool:
        try:
            return pool.submit(_call, fn, spec, args).result()
        except BrokenProcessPool:
            return spec.id, None, _error(spec, "its worker process died while processing it "
                                               "(out of memory, or a crash in a native library)")


def _collect(oid, res, err, results, errors) -> None:
    if err is None:
        results[oid] = res
    else:
        errors.append(err)


def assemble(specs: Sequence[ObjectSpec], root: Path, mesh_info: dict[str, dict]) -> tuple[Path, list[dict]]:
    """Write ``<id>.npz`` records and the manifest from the stage files."""
    rows = []
    for spec in specs:
        smp = _load(stage_file(root, "sample", spec.id))
        sal = _load(stage_file(root, "saliency", spec.id))
        bim = _load(stage_file(root, "bimanual", spec.id))
        rec = ObjectRecord(
            id=spec.id, category=spec.category, split=spec.split, points=smp["points"],
            normals=smp["normals"], part_ids=smp["part_ids"], saliency=sal["s"], labels=bim["labels"],
            center=smp["center"], scale=float(smp["scale"]), mesh_path=str(mesh_file(root, spec.id)),
        )
        rec.save(root / f"{spec.id}.npz")
        info = mesh_info.get(spec.id, {})
        rows.append({
            "id": spec.id, "category": spec.category, "split": spec.split, "source": spec.source,
            "seed": spec.seed, "units": info.get("units", "m"), "n_points": rec.n_points,
            "n_right": int((rec.labels == 1).sum()), "n_left": int((rec.labels == 2).sum()),
            "annotated": bool(sal["annotated"]) or bool(str(bim["from_file"])),
            "mesh_path": rec.mesh_path, "record": f"{spec.id}.npz",
        })
    return write_manifest(root, rows), rows


def rank_fit_summary(specs: Sequence[ObjectSpec], root: Path) -> dict[str, float]:
    """Mean Spearman correlation of the rank fit with the latent preference, per category."""
    by_cat: dict[str, list[float]] = {}
    for spec in specs:
        rho = float(_load(stage_file(root, "saliency", spec.id))["spearman"])
        if np.isfinite(rho):
            by_cat.setdefault(spec.category, []).append(rho)
    return {c: float(np.mean(v)) for c, v in by_cat.items()}
