"""`bigrasp predict`: contacts for a user's mesh, written as the README describes.

``DIR/<mesh stem>/contacts.json`` holds the two hands' contact centres and points in the INPUT's
frame and units (undoing the unit conversion and the y-up rotation), the balance distance in the
normalised frame and the refinement's iteration count and honest ``reached`` flag; beside it
``saliency.npz`` (every map) and ``maps.png``.
"""
from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InputError
from .compute_device import on_device, resolve_device
from .inference import Prediction, predict_object
from .model_set import ModelSet
from .objects.frame import frame_from_mesh
from .objects.mesh_io import Y_UP_TO_Z_UP, LoadedMesh, load_mesh
from .objects.sampling import sample_surface

log = logging.getLogger(__name__)


@dataclass
class PredictOptions:
    n_points: int = 5000
    units: str = "auto"
    up: str = "z"
    seed: int = 0
    max_faces: int = 2_000_000
    picture: bool = True


def to_input_frame(points_m: np.ndarray, loaded: LoadedMesh, up: str) -> np.ndarray:
    """Metres, z up (what the method works in) -> the file's own frame and units."""
    p = np.asarray(points_m, np.float64)
    if up == "y":
        p = p @ Y_UP_TO_Z_UP      # inverse of the rotation applied on load (orthonormal)
    return p * (1000.0 if loaded.units_detected == "mm" else 1.0)


def predict_mesh(path: str | Path, models: ModelSet, out_root: str | Path,
                 opts: PredictOptions | None = None) -> tuple[Path, dict]:
    """Run the method on one mesh; returns (its output folder, the prediction context for grasping)."""
    opts = opts or PredictOptions()
    path = Path(path)
    loaded = load_mesh(path, units=opts.units, up=opts.up, max_faces=opts.max_faces)
    sample = sample_surface(loaded.mesh, opts.n_points, seed=opts.seed)
    frame = frame_from_mesh(loaded.mesh, sample.points)
    p_norm = frame.to_normalised(sample.points).astype(np.float32)
    pred = predict_object(models, p_norm, sample.normals, scale=frame.scale)
    out = Path(out_root) / path.stem
    out.mkdir(parents=True, exist_ok=True)
    contacts = _contacts_json(path, loaded, sample.points, frame, pred, opts)
    _write_json(out / "contacts.json", contacts)
    normals = sample.normals @ Y_UP_TO_Z_UP if opts.up == "y" else sample.normals   # the input's axes, as the points
    np.savez_compressed(out / "saliency.npz", points=to_input_frame(sample.points, loaded, opts.up),
                        normals=normals, s0=pred.s0, s=pred.s, b=pred.b, labels=pred.labels,
                        b_refined=pred.b_refined, left_idx=pred.contacts.left_idx,
                        right_idx=pred.contacts.right_idx)
    if opts.picture:
        from .viz import save_maps_picture

        pts = sample.points
        save_maps_picture(pts, {"S": pred.s, "B": pred.b, "B_r": pred.b_refined}, pred.labels,
                          out / "maps.png", title=f"{path.name}: predicted contacts",
                          contacts={"left": pts[pred.contacts.left_idx], "right": pts[pred.contacts.right_idx]})
    context = {"loaded": loaded, "sample": sample, "frame": frame, "prediction": pred}
    return out, context


def _contacts_json(path: Path, loaded: LoadedMesh, points_m: np.ndarray, frame, pred: Prediction,
                   opts: PredictOptions) -> dict:
    c = pred.contacts
    hands = {}
    unit = 1000.0 if loaded.units_detected == "mm" else 1.0
    for side, idx, center in (("left", c.left_idx, c.left_center), ("right", c.right_idx, c.right_center)):
        center_m = frame.to_mesh(np.asarray(center, np.float64))
        hands[side] = {"center": to_input_frame(center_m, loaded, opts.up).round(6).tolist(),
                       "points": to_input_frame(points_m[idx], loaded, opts.up).round(6).tolist(),
                       "n_points": int(len(idx))}
        if pred.hands is not None:   # how far along the surface the set spans from where the hand goes
            hands[side]["reach"] = round(pred.hands.reach_m()[side] * unit, 6)
            hands[side]["hand_sized"] = pred.hands.hand_sized()[side]
    ref = pred.refine
    pair = pred.pair_balance
    return {
        "mesh": str(path), "units": loaded.units_detected, "up": opts.up, "n_points": int(len(points_m)),
        "left": hands["left"], "right": hands["right"],
        "balance_distance": round(pred.balance_distance, 6),      # of the two output centres above
        "balance_distance_pair": None if not np.isfinite(pair) else round(pair, 6),   # the refined pair's points
        "balance_threshold": pred.w_r,
        "balanced": bool(pred.balanced),
        "contact_method": "patch" if pred.hands is not None else "kmeans",
        "refinement_iterations": 0 if ref is None else int(ref.iterations),
        "refinement_reached": bool(ref is not None and pred.balanced),
        "refinement_ran": ref is not None,
        "frame": {"center_of_mass": to_input_frame(frame.center, loaded, opts.up).round(6).tolist(),
                  "scale": float(frame.scale) * (1000.0 if loaded.units_detected == "mm" else 1.0)},
        "notes": loaded.notes,
        "fallbacks": pred.fallbacks,
        "timings_s": {k: round(v, 4) for k, v in pred.timings.items()},
    }


def _write_json(path: Path, obj: dict) -> None:
    tmp = path.with_suffix(".tmp.json")
    tmp.write_text(json.dumps(obj, indent=2))
    tmp.replace(path)


def load_models(ref: str | None, fetch) -> ModelSet:
    """``fetch(ref) -> folder`` resolves a registry reference (tracking.download_model_set)."""
    try:
        folder = fetch(ref)
    except LookupError as exc:
        hint = "run `bigrasp run` first to train and register one" if not ref else "check --model"
        raise InputError("model" if not ref else ref, f"{exc}; {hint}") from exc
    return ModelSet.load(folder)


def predict_many(paths, models: ModelSet, out_root: str | Path, opts: PredictOptions,
                 after=None, device: str | None = "cpu", on_written=None, workers: int = 1
                 ) -> tuple[list[str], list[dict]]:
    """Every mesh in turn; a bad one gives an error entry and the others still complete.
    ``after(path, out_dir, context) -> list[str]`` adds files (grasp.json, sim.json) per mesh. The
    networks run on ``device`` (``bigrasp.compute_device``); ``after`` runs outside it, on the CPU.
    ``on_written(path)`` is called for each file as soon as its mesh is done (progress).

    With ``workers`` > 1 and an ``after`` that splits into ``prepare(path, out_dir, context) ->
    job`` (here, after the mesh's contacts) and ``run(job) -> list[str]`` (picklable: the grasp
    synthesis and lift of ``bigrasp.grasp.predict_grasp``), the ``run`` parts go to that many
    spawned worker processes, torch on one thread each, while the next meshes' contacts are
    predicted here: the files, the errors and the ``on_written`` calls come in input order, as in
    turn (a mesh whose worker ends first waits for the ones before it)."""
    dev = resolve_device(device)
    models.to(dev)
    split = after is not None and callable(getattr(after, "prepare", None)) and callable(getattr(after, "run", None))
    pool = None
    if split and workers > 1 and len(paths) > 1:
        from .worker_pool import spawn_pool
        pool = spawn_pool(workers)
    # per input: (path, files, error, the future of its worker's files or None)
    results: list[tuple] = []
    seen: dict[str, str] = {}
    try:
        for p in paths:
            stem = Path(p).stem
            if stem in seen:           # DIR/<stem>/ would be overwritten: the first input keeps it
                results.append((p, [], {"id": stem, "source": str(p), "reason": f"same file name stem as {seen[stem]}; "
                                                                             f"rename one (outputs go to <out>/{stem}/)"},
                                None))
                continue
            seen[stem] = str(p)
            try:
                with on_device(dev):
                    out, ctx = predict_mesh(p, models, out_root, opts)
                files = [str(out / "contacts.json")]
                if pool is not None:
                    results.append((p, files, None, pool.submit(after.run, after.prepare(Path(p), out, ctx))))
                    continue
                if after is not None:
                    files.extend(after(Path(p), out, ctx))
                results.append((p, _reported(files, on_written), None, None))
            except Exception as exc:   # a failure on one mesh (a bug, a simulator error) must not cost the others
                results.append((p, [], _mesh_error(p, exc), None))
        out_rows = []
        for p, files, err, fut in results:      # the workers' meshes in input order
            if fut is not None:
                try:
                    files = _reported(files + list(fut.result()), on_written)
                except Exception as exc:
                    files, err = [], _mesh_error(p, exc)
            out_rows.append((files, err))
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
    written = [f for files, _ in out_rows for f in files]
    return written, [err for _, err in out_rows if err is not None]


def _reported(files: list[str], on_written) -> list[str]:
    if on_written is not None:
        for f in files:
            on_written(f)
    return files


def _mesh_error(p, exc: BaseException) -> dict:
    from concurrent.futures.process import BrokenProcessPool

    if isinstance(exc, InputError):
        return {"id": Path(p).stem, "source": exc.source, "reason": exc.reason}
    if isinstance(exc, MemoryError):
        return {"id": Path(p).stem, "source": str(p), "reason": "out of memory"}
    if isinstance(exc, BrokenProcessPool):
        return {"id": Path(p).stem, "source": str(p), "reason": "its worker process died while grasping it "
                                                                "(out of memory, or a crash in a native library)"}
    log.debug("predict failed on %s", p, exc_info=exc)   # the traceback, at DEBUG level
    return {"id": Path(p).stem, "source": str(p), "reason": f"failed: {type(exc).__name__}: {exc}"}

