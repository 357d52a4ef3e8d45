"""BCPN: shapes, the tau mask, class weights and a short fit on synthetic objects."""
import numpy as np
import torch

from bigrasp.nets.bcpn import BCPN, mask_labels, predict_labels
from bigrasp.training.bcpn_trainer import BCPNTrainConfig, class_weights, train_bcpn
from tests.unit._bimanual_synth import synth_record

SMALL = dict(enc_widths=(16, 32, 32, 64, 128), dec_widths=(64, 32, 16))


def test_bcpn_shapes():
    model = BCPN(**SMALL)
    p, b = torch.randn(2, 30, 3), torch.rand(2, 30)
    logits, aux = model(p, b)
    assert logits.shape == (2, 30, 3) and aux.v.shape == (2, 30, 3) and aux.delta.shape == (2, 30)
    model.eval()
    assert torch.allclose(model.predict_logits(p, b), model(p, b)[0])


def test_mask_labels_and_class_weights():
    labels = torch.tensor([1, 2, 1, 0])
    b = torch.tensor([0.9, 0.4, 0.5, 0.9])
    assert mask_labels(labels, b, 0.5).tolist() == [1, 0, 1, 0]
    w = class_weights(torch.tensor([0] * 6 + [1] * 2 + [2] * 1), "balanced")
    assert torch.allclose(w, torch.tensor([9 / 18, 9 / 6, 9 / 3]))
    assert class_weights(labels, "none") is None


def test_short_fit_classifies_labelled_points():
    recs = [synth_record(i, handle_side=(-1) ** i) for i in range(2)]
    maps = [np.where(r.labels > 0, 0.9, 0.1).astype(np.float32) for r in recs]
    cfg = BCPNTrainConfig(epochs=15, n_points=256, batch_size=2, lr=3e-3, **SMALL)
    model, hist = train_bcpn(recs, maps, cfg)
    assert hist["epochs"][-1]["loss"] < hist["epochs"][0]["loss"]
    pred = predict_labels(model, recs[0].normalised_points, maps[0], tau=cfg.tau)
    lab = recs[0].labels > 0
    acc = (pred[lab] == recs[0].labels[lab]).mean()
    print("BCPN labelled accuracy", acc, hist["epochs"][-1])
    assert acc > 0.8
    assert set(np.unique(pred)) <= {0, 1, 2}
