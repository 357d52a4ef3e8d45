"""The ``device`` setting (bigrasp.compute_device). No GPU here: the placement is checked on torch's
``meta`` device, which raises on any op that mixes it with a CPU tensor, as CUDA does."""
import re
from pathlib import Path

import numpy as np
import pytest
import torch

import bigrasp
from bigrasp.compute_device import on_device, resolve_device
from bigrasp.errors import InputError
from bigrasp.experiments import stages as S
from bigrasp.nets.bcpn import BCPN
from bigrasp.training.bspn_trainer import (BSPNTrainConfig, build_bspn, bspn_loss_terms, prepare_training_set,
                                           run_model)
from bigrasp.training.correspondence import pack_correspondences
from tests.unit._bimanual_synth import synth_record

SMALL = dict(enc_widths=(8, 16, 16, 16, 32), dec_widths=(16, 16, 8))


def test_resolve_device_names():
    assert resolve_device("cpu") == torch.device("cpu")
    assert resolve_device(" CPU ") == torch.device("cpu")
    assert resolve_device("auto").type == ("cuda" if torch.cuda.is_available() else "cpu")
    assert resolve_device(None) == resolve_device("auto")
    for bad in ("tpu", "gpu0", "cuda:x"):
        with pytest.raises(InputError, match="config device"):
            resolve_device(bad)


@pytest.mark.skipif(torch.cuda.is_available(), reason="a CUDA device is present")
def test_cuda_without_a_gpu_is_a_clear_error():
    with pytest.raises(InputError, match="no CUDA device"):
        resolve_device("cuda")
    with pytest.raises(InputError, match="no CUDA device"):
        with on_device("cuda:0"):
            pass


def test_on_device_sets_and_restores_the_default():
    before = torch.get_default_device()
    with on_device("meta") as dev:
        assert dev.type == "meta"
        assert torch.zeros(2).device.type == "meta"
        assert torch.as_tensor(np.zeros(3)).device.type == "meta"
    assert torch.get_default_device() == before and torch.zeros(1).device == before
    with pytest.raises(RuntimeError):          # restored on an exception as well
        with on_device("meta"):
            raise RuntimeError("boom")
    assert torch.get_default_device() == before


def test_a_bspn_training_step_stays_on_the_stage_device(monkeypatch):
    """Data preparation, correspondences, forward, every loss term and backward all on ``meta``:
    a tensor built on the CPU anywhere in the step would raise (meta refuses mixed devices).
    ``nonzero`` has no data on meta: it is told to assume every element is set (shapes only)."""
    import torch.fx.experimental._config as fx_config
    monkeypatch.setattr(fx_config, "meta_nonzero_assume_all_nonzero", True)
    recs = [synth_record(i, n=64, handle_side=(-1) ** i) for i in range(2)]
    cfg = BSPNTrainConfig(epochs=1, n_points=64, batch_size=2, **SMALL)
    with on_device("meta"):
        data = prepare_training_set(recs, [r.saliency for r in recs], cfg)
        model = build_bspn(cfg)
        packed = pack_correspondences(data.corr)
        out = run_model(model, data.points, data.labels.new_zeros(data.points.shape[:2]).float() + 0.5, False)
        terms = bspn_loss_terms(out, data.points, data.labels, out.b.detach(), packed, cfg, "base")
        terms["total"].backward()
    assert data.points.device.type == "meta" and packed.query_idx.device.type == "meta"
    assert all(t.device.type == "meta" for t in terms.values())
    assert all(p.grad is not None and p.grad.device.type == "meta" for p in model.parameters() if p.requires_grad)


def test_bcpn_forward_stays_on_the_stage_device():
    with on_device("meta"):
        net = BCPN((8, 16, 16, 16, 32), (16, 16, 8), canonical_yaw=True)
        p, b = torch.zeros(2, 64, 3), torch.zeros(2, 64)
        logits = net.predict_logits(p, b, b)
    assert logits.device.type == "meta" and logits.shape == (2, 64, 3)


def test_a_stage_runs_on_cpu_and_saves_cpu_weights(tmp_path):
    rec = synth_record(0, n=64)
    small = {"epochs": 1, "points_per_object": 32, "batch_size": 16, "k": 8, "patch_widths": [8], "head_widths": [8]}
    out = S.sspn_stage(tmp_path, [rec], small, device="cpu")
    state = torch.load(out["model"], weights_only=True)
    assert state["model"] and all(t.device.type == "cpu" for t in state["model"].values())
    with pytest.raises(InputError, match="config device"):
        S.sspn_stage(tmp_path, [rec], small, device="tpu")


# modules whose code runs inside ``on_device``: numpy -> torch by as_tensor, torch -> numpy with force
DEVICE_CODE = ("nets", "training", "inference.py", "refinement.py", "evaluation.py", "losses.py", "physics.py")
ALLOWED = {("training/checkpoint.py", "from_numpy")}   # writes checkpoints: CPU tensors on purpose


def test_device_code_keeps_the_placement_rules():
    root = Path(bigrasp.__file__).parent
    files = [f for d in DEVICE_CODE for f in ((root / d).rglob("*.py") if (root / d).is_dir() else [root / d])]
    bad = []
    for f in files:
        rel = f.relative_to(root).as_posix()
        for n, line in enumerate(f.read_text().splitlines(), 1):
            code = line.split("#")[0]
            if "torch.from_numpy(" in code and (rel, "from_numpy") not in ALLOWED:
                bad.append(f"{rel}:{n}: torch.from_numpy (use torch.as_tensor)")
            if re.search(r"\.numpy\(\)", code) and ".cpu().numpy()" not in code:
                bad.append(f"{rel}:{n}: .numpy() (use .numpy(force=True))")
    assert len(files) > 15 and not bad, "\n".join(bad)
