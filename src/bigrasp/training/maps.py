"""Per-object saliency maps computed by a trained stage, kept as one ``.npz`` keyed by object id
so that the next stage (and the report) can read them without re-running the network."""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from ..nets.correction import apply_correction
from ..nets.sspn import sspn_saliency_map
from ..records import ObjectRecord
from .iterative import predict_bimanual


def save_maps(path: str | Path, maps: dict[str, np.ndarray]) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, **{k: np.asarray(v, np.float32) for k, v in maps.items()})
    tmp.replace(path)
    return path


def load_maps(path: str | Path, ids: Sequence[str] | None = None) -> dict[str, np.ndarray]:
    with np.load(path) as z:
        keys = list(ids) if ids is not None else list(z.files)
        return {k: z[k] for k in keys}


@torch.inference_mode()
def sspn_maps(model, records: Sequence[ObjectRecord]) -> dict[str, np.ndarray]:
    return {r.id: sspn_saliency_map(model, r.normalised_points, r.normals) for r in records}


@torch.inference_mode()
def correction_maps(model, records: Sequence[ObjectRecord], s0: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {r.id: apply_correction(model, r.normalised_points, s0[r.id]) for r in records}


@torch.inference_mode()
def bimanual_maps(model, records: Sequence[ObjectRecord], s: dict[str, np.ndarray], cfg,
                  chain=()) -> dict[str, np.ndarray]:
    out = {}
    for r in records:
        b, _ = predict_bimanual(model, r.normalised_points, s[r.id], cfg, chain=chain)
        out[r.id] = np.clip(np.asarray(b, np.float32), 0.0, 1.0)
    return out
