import numpy as np
import pytest
import torch

from bigrasp.errors import InputError
from bigrasp.training.checkpoint import FileCheckpoint, to_safe_state
from bigrasp.training.correction_trainer import CorrectionConfig, train_correction
from bigrasp.training.sspn_trainer import SSPNConfig, train_sspn
from tests.unit.test_correction import labelled_record
from tests.unit.test_sspn import SMALL as SSPN_SMALL
from tests.unit.test_sspn import ellipsoid_record


def test_save_load_round_trip_with_weights_only(tmp_path):
    ck = FileCheckpoint(tmp_path / "ck", "run")
    assert not ck.exists() and ck.load() is None
    model = torch.nn.Linear(3, 2)
    state = {"model": model.state_dict(), "arr": np.arange(4.0), "x": np.float32(1.5),
             "nested": {"a": [1, 2, (3, "s")], "b": None}, "flag": True}
    ck.save(state, epoch=7)
    assert ck.exists() and [p.name for p in ck.directory.iterdir()] == ["run.pt"]  # no temp file left
    raw = torch.load(ck.path, weights_only=True)   # loadable with the safe loader
    got = ck.load()
    assert got["epoch"] == 7 == raw["epoch"]
    assert torch.equal(got["model"]["weight"], model.weight.detach())
    assert torch.equal(got["arr"], torch.arange(4.0, dtype=torch.float64))
    assert got["x"] == 1.5 and got["nested"] == {"a": [1, 2, [3, "s"]], "b": None} and got["flag"] is True
    ck.save({"v": 1}, epoch=8)                      # keeps only the latest
    assert ck.load() == {"v": 1, "epoch": 8, "saved_epoch": 8}
    ck.save({"v": 2, "epoch": 10}, epoch=9)         # a caller's own "epoch" is kept
    assert ck.load() == {"v": 2, "epoch": 10, "saved_epoch": 9}
    ck.clear()
    assert not ck.exists() and ck.load() is None


def test_unsafe_values_and_corrupt_files_raise(tmp_path):
    with pytest.raises(InputError):
        to_safe_state({"f": object()})
    ck = FileCheckpoint(tmp_path, "bad")
    ck.path.write_bytes(b"not a checkpoint")
    with pytest.raises(InputError):
        ck.load()
    with pytest.raises(InputError):
        FileCheckpoint(tmp_path, "a/b")


def test_sspn_training_resumes_from_the_saved_epoch(tmp_path):
    recs = [ellipsoid_record(i, 300) for i in range(2)]
    small = {**SSPN_SMALL, "points_per_object": 100, "batch_size": 50}
    full = train_sspn(recs, SSPNConfig(epochs=4, seed=1, **small))
    cfg = SSPNConfig(epochs=2, seed=1, checkpoint_dir=str(tmp_path), **small)
    train_sspn(recs, cfg)                            # "killed" after epoch 1
    assert FileCheckpoint(tmp_path, "sspn").load()["epoch"] == 1
    seen = []
    cfg.epochs = 4
    resumed = train_sspn(recs, cfg, on_epoch=lambda e, m: seen.append(e))
    assert seen == [2, 3]
    for a, b in zip(full.state_dict().values(), resumed.state_dict().values()):
        assert torch.allclose(a, b, atol=1e-6)


def test_correction_training_resumes_from_the_saved_epoch(tmp_path):
    recs = [labelled_record(i, 200) for i in range(3)]
    s0 = [r.saliency for r in recs]
    small = dict(encoder_widths=(16, 32), decoder_widths=(16,), batch_size=2, n_points=128)
    full = train_correction(recs, s0, CorrectionConfig(epochs=3, **small))
    cfg = CorrectionConfig(epochs=1, checkpoint_dir=str(tmp_path), **small)
    train_correction(recs, s0, cfg)
    seen = []
    cfg.epochs = 3
    resumed = train_correction(recs, s0, cfg, on_epoch=lambda e, m: seen.append(e))
    assert seen == [1, 2]
    for a, b in zip(full.state_dict().values(), resumed.state_dict().values()):
        assert torch.allclose(a.float(), b.float(), atol=1e-6)


def test_resuming_with_a_different_architecture_is_refused(tmp_path):
    recs = [ellipsoid_record(i, 200) for i in range(2)]
    small = {**SSPN_SMALL, "points_per_object": 50, "batch_size": 50}
    train_sspn(recs, SSPNConfig(epochs=1, checkpoint_dir=str(tmp_path), **small))
    with pytest.raises(InputError, match="different SSPN architecture"):
        train_sspn(recs, SSPNConfig(epochs=2, checkpoint_dir=str(tmp_path), **{**small, "patch_widths": (16, 32)}))
