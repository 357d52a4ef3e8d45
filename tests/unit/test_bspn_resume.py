"""A BSPN training killed mid-way resumes from its last checkpoint and ends exactly where an
uninterrupted run ends (the trainer is seeded per epoch)."""
import pytest
import torch

from bigrasp.training.bspn_trainer import BSPNTrainConfig, train_bspn
from bigrasp.training.checkpoint import FileCheckpoint

from ._bimanual_synth import synth_record

CFG = BSPNTrainConfig(epochs=6, n_points=128, batch_size=2, K=2, M=2, m=2, checkpoint_every=2,
                      enc_widths=(16, 16, 16, 16, 32), dec_widths=(32, 16, 16), lr=1e-2)


class Killed(Exception):
    pass


class KillAfter(FileCheckpoint):
    """Saves like a file checkpoint, then 'kills' the run after the n-th save."""

    def __init__(self, directory, name, n):
        super().__init__(directory, name)
        self.left = n

    def save(self, state, epoch):
        super().save(state, epoch)
        self.left -= 1
        if self.left == 0:
            raise Killed()


def test_killed_training_resumes_and_matches_uninterrupted(tmp_path):
    recs = [synth_record(i, n=128, handle_side=(-1) ** i) for i in range(2)]
    maps = [r.saliency for r in recs]
    full, full_hist = train_bspn(recs, maps, CFG)
    with pytest.raises(Killed):
        train_bspn(recs, maps, CFG, checkpoint=KillAfter(tmp_path, "bspn", 2))  # dies after epoch 4
    epochs_seen = []
    resumed, hist = train_bspn(recs, maps, CFG, checkpoint=FileCheckpoint(tmp_path, "bspn"),
                               on_epoch=lambda e, m: epochs_seen.append(e))
    assert epochs_seen == [4, 5]                       # only the epochs after the checkpoint ran
    assert len(hist["epochs"]) == 6 and len(hist["updates"]) == len(full_hist["updates"])
    for (k, a), b in zip(full.state_dict().items(), resumed.state_dict().values()):
        assert torch.allclose(a.float(), b.float(), atol=1e-5), k
