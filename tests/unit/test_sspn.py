import numpy as np
import pytest
import torch

from bigrasp.errors import InputError
from bigrasp.nets.sspn import SSPN, SSPNArch, gather_patches, knn_indices, sspn_saliency_map
from bigrasp.records import ObjectRecord
from bigrasp.training.sspn_trainer import SSPNConfig, sspn_from_state, sspn_to_state, train_sspn


def ellipsoid_record(seed: int, n: int = 1000) -> ObjectRecord:
    """A random ellipsoid whose saliency is its normalised height (a learnable target)."""
    rng = np.random.default_rng(seed)
    axes = rng.uniform(0.5, 1.5, 3)
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    p = u * axes
    normals = u / axes
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    z = p[:, 2]
    return ObjectRecord(
        id=f"ell{seed}", category="vase", split="train", points=(p + [0.1, 0.2, 0.3]).astype(np.float32),
        normals=normals.astype(np.float32), part_ids=np.full(n, -1), saliency=((z - z.min()) / np.ptp(z)).astype(np.float32),
        labels=np.zeros(n, np.int64), center=np.array([0.1, 0.2, 0.3]), scale=float(np.linalg.norm(p, axis=1).max()),
        mesh_path="")


SMALL = dict(k=16, patch_widths=(32, 64), head_widths=(64, 32), points_per_object=400, batch_size=200)


def test_knn_matches_brute_force():
    p = np.random.default_rng(0).normal(size=(200, 3)).astype(np.float32)
    idx = knn_indices(p, 8)
    d = ((p[:, None] - p[None]) ** 2).sum(-1)
    ref = np.sort(d, axis=1)[:, :8]
    assert idx.shape == (200, 8) and (idx[:, 0] == np.arange(200)).all()
    assert np.allclose(np.take_along_axis(d, idx, 1), ref, atol=1e-5)
    assert knn_indices(p[:5], 8).shape == (5, 8)  # fewer points than k: neighbours repeat


def test_fast_cloud_path_equals_patch_reference():
    torch.manual_seed(0)
    model = SSPN(SSPNArch(k=12)).eval()
    rec = ellipsoid_record(1, 300)
    p, n = torch.from_numpy(rec.normalised_points), torch.from_numpy(rec.normals)
    knn = torch.from_numpy(knn_indices(rec.normalised_points, 12))
    idx = torch.arange(0, 300, 7)
    with torch.no_grad():
        ref = model(*gather_patches(p, n, knn, idx))
        fast = model.forward_cloud(p, n, knn, idx)
    assert torch.allclose(ref, fast, atol=1e-5)
    s = sspn_saliency_map(model, rec.normalised_points, rec.normals, batch_size=64)
    assert s.shape == (300,) and s.min() >= 0 and s.max() <= 1
    assert np.allclose(s[idx.numpy()], ref.numpy(), atol=1e-5)


def test_sspn_learns_height_saliency_on_a_held_out_object():
    train = [ellipsoid_record(i) for i in range(3)]
    losses = []
    model = train_sspn(train, SSPNConfig(epochs=8, lr=3e-3, seed=0, **SMALL),
                       on_epoch=lambda e, m: losses.append(m["loss"]))
    test = ellipsoid_record(42, 2000)
    s = sspn_saliency_map(model, test.normalised_points, test.normals)
    assert len(losses) == 8 and losses[-1] < losses[0]
    assert np.corrcoef(s, test.saliency)[0, 1] > 0.8


def test_state_round_trip_and_determinism():
    train = [ellipsoid_record(i, 300) for i in range(2)]
    cfg = SSPNConfig(epochs=1, seed=5, **SMALL)
    a, b = train_sspn(train, cfg), train_sspn(train, cfg)
    rec = ellipsoid_record(9, 200)
    sa = sspn_saliency_map(a, rec.normalised_points, rec.normals)
    assert np.array_equal(sa, sspn_saliency_map(b, rec.normalised_points, rec.normals))
    c = sspn_from_state(sspn_to_state(a))
    assert np.array_equal(sa, sspn_saliency_map(c, rec.normalised_points, rec.normals))


def test_bad_inputs_raise():
    model = SSPN()
    with pytest.raises(InputError):
        sspn_saliency_map(model, np.zeros((10, 3)), np.zeros((9, 3)))
    with pytest.raises(InputError):
        sspn_saliency_map(model, np.full((10, 3), np.nan), np.zeros((10, 3)))
    with pytest.raises(InputError):
        train_sspn([], SSPNConfig(epochs=1))
