"""ModelSet save/load keeps every network, the BSPN update-time snapshots and the yaw frame."""
import json

import numpy as np
import torch

from bigrasp.model_set import InferenceConfig, ModelSet
from bigrasp.nets.bcpn import BCPN
from bigrasp.nets.correction import CorrectionModule
from bigrasp.nets.sspn import SSPN
from bigrasp.training.bspn_trainer import BSPNTrainConfig, build_bspn
from bigrasp.training.iterative import predict_bimanual
from bigrasp.training.sspn_trainer import SSPNConfig

W = dict(enc_widths=(8, 16, 16, 16, 32), dec_widths=(16, 16, 8))


def _set(chain_len: int) -> ModelSet:
    torch.manual_seed(0)
    cfg = InferenceConfig(bspn=BSPNTrainConfig(**W, m=4), bcpn_arch={**W, "canonical_yaw": True})
    chain = []
    for k in range(chain_len):
        torch.manual_seed(10 + k)
        net = build_bspn(cfg.bspn)
        torch.manual_seed(10 + k)
        for prm in net.parameters():
            prm.data.normal_(0, 0.3)
        chain.append(net.eval())
    ms = ModelSet(SSPN(SSPNConfig(k=8).arch()), CorrectionModule(W["enc_widths"], W["dec_widths"], True),
                  build_bspn(cfg.bspn), BCPN(**W, canonical_yaw=True), cfg, bspn_chain=chain)
    for m in (ms.sspn, ms.correction, ms.bspn, ms.bcpn):
        m.eval()
    return ms


def test_round_trip_keeps_the_chain_and_its_predictions(tmp_path):
    ms = _set(2)
    loaded = ModelSet.load(ms.save(tmp_path / "set"))
    assert len(loaded.bspn_chain) == 2
    assert loaded.correction.canonical_yaw and loaded.bspn.canonical_yaw and loaded.bcpn.canonical_yaw
    p = np.random.default_rng(0).normal(size=(50, 3)).astype(np.float32)
    s = np.random.default_rng(1).uniform(size=50).astype(np.float32)
    a, ha = predict_bimanual(ms.bspn, p, s, ms.config.bspn, chain=ms.bspn_chain)
    b, hb = predict_bimanual(loaded.bspn, p, s, loaded.config.bspn, chain=loaded.bspn_chain)
    assert len(ha) == len(hb) == 3 and np.allclose(a, b, atol=1e-6)


def test_sets_saved_before_the_yaw_frame_load_without_it(tmp_path):
    folder = _set(0).save(tmp_path / "old")
    raw = json.loads((folder / "model_set.json").read_text())
    del raw["bspn"]["canonical_yaw"]
    (folder / "model_set.json").write_text(json.dumps(raw))
    state = torch.load(folder / "correction.pt", weights_only=True)
    del state["canonical_yaw"]
    torch.save(state, folder / "correction.pt")
    loaded = ModelSet.load(folder)
    assert not loaded.bspn.canonical_yaw and not loaded.correction.canonical_yaw
