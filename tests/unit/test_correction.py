import numpy as np
import pytest
import torch

from bigrasp.errors import InputError
from bigrasp.losses import correction_loss
from bigrasp.nets.correction import CorrectionModule, apply_correction
from bigrasp.records import ObjectRecord
from bigrasp.training.correction_trainer import (CorrectionConfig, correction_from_state,
                                                  correction_to_state, train_correction)

# canonical_yaw off: these ellipsoids carry the hands on +x / -x, a side no yaw-free cue identifies
SMALL = dict(encoder_widths=(32, 64, 128), decoder_widths=(64, 32), batch_size=2, n_points=128, lr=3e-3,
             canonical_yaw=False)


def labelled_record(seed: int, n: int = 600) -> ObjectRecord:
    """Ellipsoid with right labels on +x, left on -x and an S° that ignores them (height-based)."""
    rng = np.random.default_rng(seed)
    axes = rng.uniform(0.6, 1.4, 3)
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    p = u * axes
    labels = np.zeros(n, np.int64)
    labels[p[:, 0] > 0.5 * axes[0]] = 1
    labels[p[:, 0] < -0.6 * axes[0]] = 2
    s0 = np.clip(0.5 + 0.3 * p[:, 2] / axes[2] + 0.05 * rng.normal(size=n), 0, 1)
    return ObjectRecord(id=f"o{seed}", category="mug", split="train", points=p.astype(np.float32),
                        normals=u.astype(np.float32), part_ids=np.full(n, -1), saliency=s0.astype(np.float32),
                        labels=labels, center=np.zeros(3), scale=float(np.linalg.norm(p, axis=1).max()), mesh_path="")


def test_untrained_module_returns_s0():
    torch.manual_seed(0)
    model = CorrectionModule((16, 32), (16,))
    rec = labelled_record(0, 100)
    assert np.allclose(apply_correction(model, rec.normalised_points, rec.saliency), rec.saliency)


def test_short_fit_raises_right_and_lowers_the_rest():
    recs = [labelled_record(i) for i in range(4)]
    losses = []
    model = train_correction(recs, [r.saliency for r in recs], CorrectionConfig(epochs=30, seed=0, **SMALL),
                             on_epoch=lambda e, m: losses.append(m["loss"]))
    assert losses[-1] < losses[0]
    for rec in recs[:2] + [labelled_record(77)]:   # two training objects and a held-out one
        s = apply_correction(model, rec.normalised_points, rec.saliency)
        right = rec.labels == 1
        assert s[right].mean() > rec.saliency[right].mean() + 0.1
        assert s[~right].mean() < rec.saliency[~right].mean() - 0.1
        assert s.min() >= 0.0 and s.max() <= 1.0


def test_training_loss_is_eq2_of_the_unclipped_sum():
    torch.manual_seed(0)
    model = CorrectionModule((16, 32), (16,))
    rec = labelled_record(1, 50)
    p, s0 = torch.from_numpy(rec.normalised_points)[None], torch.from_numpy(rec.saliency)[None]
    lab = torch.from_numpy(rec.labels)[None]
    ref = (torch.where(lab == 1, (s0 - 1) ** 2, s0 ** 2)).mean()   # S^c = 0 at init
    with torch.no_grad():
        assert float(correction_loss(model(p, s0), lab)) == pytest.approx(float(ref), rel=1e-6)


def test_batchnorm_recalibration_makes_eval_match_training_mode():
    recs = [labelled_record(i, 200) for i in range(2)]
    model = train_correction(recs, [r.saliency for r in recs],
                             CorrectionConfig(epochs=5, **{**SMALL, "batch_size": 2, "n_points": 200}))
    p = torch.stack([torch.from_numpy(r.normalised_points) for r in recs])
    s0 = torch.stack([torch.from_numpy(r.saliency) for r in recs])
    with torch.no_grad():
        eval_out = model.eval()(p, s0)
        train_out = model.train()(p, s0)   # batch statistics of exactly the recalibration batch
    assert torch.allclose(eval_out, train_out, atol=1e-2)  # running var is unbiased: n/(n-1)


def test_state_round_trip_and_bad_inputs():
    recs = [labelled_record(i, 200) for i in range(2)]
    model = train_correction(recs, [r.saliency for r in recs], CorrectionConfig(epochs=2, **SMALL))
    clone = correction_from_state(correction_to_state(model))
    rec = recs[0]
    assert np.array_equal(apply_correction(model, rec.normalised_points, rec.saliency),
                          apply_correction(clone, rec.normalised_points, rec.saliency))
    with pytest.raises(InputError):
        train_correction(recs, [recs[0].saliency], CorrectionConfig(epochs=1, **SMALL))
    with pytest.raises(InputError):
        apply_correction(model, rec.normalised_points, rec.saliency[:-1])
