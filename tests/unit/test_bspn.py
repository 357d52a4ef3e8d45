"""BSPN network shapes, the fast decoder path, the FLOP count and a tiny training run."""
from dataclasses import replace

import numpy as np
import pytest
import torch

from bigrasp.errors import InputError
from bigrasp.nets.bspn import BSPN, bimanual_map, bspn_flops_per_step, bspn_forward_flops
from bigrasp.nets.pointnet import PointNetDecoder, PointNetEncoder, shared_mlp
from bigrasp.training.bspn_trainer import BSPNTrainConfig, train_bspn
from bigrasp.training.iterative import iterate_bimanual

from tests.unit._bimanual_synth import synth_record

SMALL = dict(enc_widths=(16, 32, 32, 64, 128), dec_widths=(64, 32, 16))


def test_bspn_shapes_and_inference_path():
    model = BSPN(**SMALL)
    p, s = torch.randn(2, 50, 3), torch.rand(2, 50)
    out = model(p, s)
    assert out.v.shape == (2, 50, 3) and out.delta.shape == (2, 50)
    assert torch.allclose(out.b, s + out.delta)
    model.eval()
    assert torch.allclose(model.predict_delta(p, s), model(p, s).delta)
    b = bimanual_map(s, torch.full_like(s, 2.0))
    assert b.max() == 1.0


def test_split_decoder_equals_decoder_on_concatenation():
    torch.manual_seed(0)
    enc, dec = PointNetEncoder(4), PointNetDecoder(1088, 3)
    enc.eval(), dec.eval()
    x = torch.randn(2, 4, 40)                                  # channels-first (B, C, N)
    ref = dec(enc(x))                                          # (B, 3, N)
    local, glob = enc.encode(x.transpose(1, 2))
    assert torch.allclose(dec.decode(local, glob).transpose(1, 2), ref, atol=1e-5)
    assert len([m for m in enc.modules() if isinstance(m, torch.nn.Linear)]) == 5
    assert len([m for m in dec.modules() if isinstance(m, torch.nn.Linear)]) == 4
    for norm in ("batch", "none"):
        e, d = PointNetEncoder(4, norm=norm).eval(), PointNetDecoder(1088, 3, norm=norm).eval()
        local, glob = e.encode(x.transpose(1, 2))
        assert torch.allclose(d.decode(local, glob).transpose(1, 2), d(e(x)), atol=1e-5)
    conv = shared_mlp([4, 8, 2])
    assert conv(torch.randn(3, 4, 10)).shape == (3, 2, 10)


def test_flops_count_matches_layer_widths():
    enc = 2 * (4 * 64 + 64 * 128 + 128 * 128 + 128 * 256 + 256 * 1024)
    dec = 2 * (64 * 512 + 512 * 256 + 256 * 128) * 2 + 2 * 128 * (3 + 1)
    per_obj = 2 * 2 * 1024 * 512
    assert bspn_forward_flops(10, 2) == 2 * (10 * (2 * enc + dec) + per_obj)
    assert bspn_flops_per_step(5000, 8) == 3 * bspn_forward_flops(5000, 8)


def test_train_bspn_rejects_mismatched_maps():
    rec = synth_record(0)
    with pytest.raises(InputError):
        train_bspn([rec], [rec.saliency[:-1]], BSPNTrainConfig(epochs=1, n_points=64, **SMALL))


def test_tiny_training_lowers_loss_and_raises_labelled_b():
    recs = [synth_record(i, handle_side=(-1) ** i) for i in range(3)]
    cfg = BSPNTrainConfig(epochs=60, n_points=256, batch_size=3, lr=1e-2, K=1000,
                          **SMALL)
    seen = []
    model, hist = train_bspn(recs, [r.saliency for r in recs], cfg,
                             on_epoch=lambda e, m: seen.append(e))
    ep = hist["epochs"]
    assert seen == list(range(60))
    assert ep[-1]["total"] < 0.5 * ep[0]["total"]
    assert ep[-1]["mean_labelled_b"] > ep[0]["mean_labelled_b"] + 0.1
    assert hist["s_maps"].shape == (3, 256) and np.array_equal(hist["point_idx"][0], np.arange(256))
    b, _ = iterate_bimanual(model, recs[0].normalised_points, recs[0].saliency,
                            replace(cfg, iterative=False), labels=recs[0].labels)
    left = recs[0].labels == 2
    assert b[left].mean() > recs[0].saliency[left].mean() + 0.1   # the left hand was raised
    print("tiny BSPN:", ep[0], ep[-1], hist["updates"], "eval left B", b[left].mean())


def test_ablation_switches_change_the_loss_terms():
    recs = [synth_record(i, n=64) for i in range(2)]
    maps = [r.saliency for r in recs]
    base = BSPNTrainConfig(epochs=1, n_points=64, batch_size=2, enc_widths=(8, 16, 16, 16, 32),
                           dec_widths=(16, 16, 8))
    _, h = train_bspn(recs, maps, replace(base, variant_vectors_only=True))
    e = h["epochs"][0]
    assert e["l_a"] == 0.0 and e["l_p"] == 0.0 and e["total"] == pytest.approx(e["l_c"])
    _, h = train_bspn(recs, maps, replace(base, use_lp=False))
    assert h["epochs"][0]["l_p"] == 0.0 and h["epochs"][0]["l_a"] > 0.0
    _, full = train_bspn(recs, maps, base)
    _, ro = train_bspn(recs, maps, replace(base, gt_vectors="right_only"))
    assert ro["epochs"][0]["l_c"] < full["epochs"][0]["l_c"]        # fewer points have GT
    with pytest.raises(InputError):
        train_bspn(recs, maps, replace(base, gt_vectors="left"))
