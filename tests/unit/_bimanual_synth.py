"""Synthetic bimanual objects for the BSPN/BCPN tests: a cylinder with a handle blob (right hand,
label 1) and the far side of the body (left hand, label 2)."""
import numpy as np

from bigrasp.records import ObjectRecord


def synth_record(seed: int = 0, n: int = 256, handle_side: float = 1.0) -> ObjectRecord:
    rng = np.random.default_rng(seed)
    n_handle = n // 5
    theta = rng.uniform(0, 2 * np.pi, n - n_handle)
    z = rng.uniform(-1.0, 1.0, n - n_handle)
    r = 0.5 + 0.05 * seed
    body = np.stack([r * np.cos(theta), r * np.sin(theta), z], axis=1)
    handle = rng.normal([handle_side * (r + 0.3), 0.0, 0.2], 0.08, size=(n_handle, 3))
    pts = np.concatenate([body, handle]).astype(np.float32)
    labels = np.zeros(n, dtype=np.int64)
    labels[n - n_handle:] = 1
    far = (pts[:, 0] * handle_side < -0.35) & (np.abs(pts[:, 2] - 0.2) < 0.4)
    labels[: n - n_handle][far[: n - n_handle]] = 2
    sal = np.where(labels == 1, 0.95, 0.1).astype(np.float32)
    center = pts.mean(0).astype(np.float64)
    scale = float(np.linalg.norm(pts - center, axis=1).max())
    return ObjectRecord(
        id=f"synth{seed}", category="mug", split="train", points=pts,
        normals=np.zeros_like(pts), part_ids=np.full(n, -1, dtype=np.int64), saliency=sal,
        labels=labels, center=center, scale=scale, mesh_path="")
