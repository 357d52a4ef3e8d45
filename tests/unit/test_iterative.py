"""The iterative learning strategy: schedule, stop conditions, inference iteration, resume."""
import copy
from dataclasses import replace

import numpy as np
import torch

from bigrasp.training.bspn_trainer import BSPNTrainConfig, train_bspn
from bigrasp.training.iterative import (IterationState, iterate_bimanual, maybe_update,
                                        schedule_due, stop_metrics, vectors_only_saliency)

from tests.unit._bimanual_synth import synth_record

TINY = dict(enc_widths=(8, 16, 16, 16, 32), dec_widths=(16, 16, 8), n_points=64, batch_size=2)


def test_schedule_fires_at_k_plus_multiples_of_m_at_most_m_times():
    cfg = BSPNTrainConfig(K=10, M=5, m=3, sigma_s=2.0)       # sigma_s unreachable: never stops
    state, fired = IterationState(), []
    for epoch in range(60):
        new = maybe_update(epoch, state, cfg, lambda: (torch.zeros(1), 0.0, 1.0))
        if new is not None:
            fired.append(epoch)
    assert fired == [10, 15, 20] and state.t == 3
    assert not schedule_due(9, 0, 10, 5, 3) and schedule_due(25, 2, 10, 5, 3)


def test_schedule_stops_when_both_conditions_hold():
    cfg = BSPNTrainConfig(K=0, M=1, m=10)
    metrics = iter([(0.5, 0.05), (0.9, 0.3), (0.85, 0.1), (0.9, 0.01)])  # 3rd proposal stops
    state, fired, calls = IterationState(), [], []

    def propose():
        calls.append(1)
        mb, bal = next(metrics)
        return torch.zeros(1), mb, bal

    for epoch in range(10):
        if maybe_update(epoch, state, cfg, propose) is not None:
            fired.append(epoch)
    assert fired == [0, 1] and state.stopped and len(calls) == 3


def test_schedule_off_for_baseline5():
    cfg = BSPNTrainConfig(K=0, M=1, m=5, iterative=False)
    assert maybe_update(0, IterationState(), cfg, lambda: 1 / 0) is None


class ConstantDelta(torch.nn.Module):
    """Mock BSPN: ΔS = +0.1 everywhere, V = 0."""

    def predict_delta(self, p, s):
        return torch.full_like(s, 0.1)

    def predict_vectors(self, p, s):
        return torch.zeros_like(p)


def test_iterate_bimanual_stops_on_conditions_or_after_m_updates():
    rec = synth_record(0, n=64)
    p, lab = rec.normalised_points, rec.labels
    s = np.full(64, 0.3, dtype=np.float32)
    cfg = BSPNTrainConfig(m=20, sigma_s=0.8, sigma_p=10.0)
    b, hist = iterate_bimanual(ConstantDelta(), p, s, cfg, labels=lab)
    assert [round(h["mean_b"], 3) for h in hist] == [0.4, 0.5, 0.6, 0.7, 0.8]
    assert np.allclose(b, 0.8)
    b, hist = iterate_bimanual(ConstantDelta(), p, s, replace(cfg, m=2), labels=lab)
    assert len(hist) == 3 and np.allclose(b, 0.6)              # m = 2 updates, 3 passes
    b, hist = iterate_bimanual(ConstantDelta(), p, s, replace(cfg, iterative=False))
    assert len(hist) == 1 and np.allclose(b, 0.4)


def test_stop_metrics_known_values():
    pts = torch.tensor([[[1.0, 0, 0], [-1.0, 0, 0], [-0.6, 0, 0], [0, 0, 0]]])
    lab = torch.tensor([[1, 2, 2, 0]])
    b = torch.tensor([[0.9, 0.3, 0.7, 0.2]])
    mean_b, bal = stop_metrics(pts, b, lab)
    assert abs(mean_b - (0.9 + 0.3 + 0.7) / 3) < 1e-6 and abs(bal - 0.2) < 1e-6


def test_vectors_only_takes_saliency_of_pointed_point():
    class Shift(ConstantDelta):
        def predict_vectors(self, p, s):
            return torch.roll(p, -1, dims=1) - p                 # point i -> point i+1
    p = np.random.default_rng(0).normal(size=(10, 3)).astype(np.float32)
    s = np.linspace(0, 0.9, 10, dtype=np.float32)
    assert np.allclose(vectors_only_saliency(Shift(), p, s), np.roll(s, -1))


def test_training_runs_updates_at_k_then_every_m_epochs():
    recs = [synth_record(i, n=64) for i in range(2)]
    cfg = BSPNTrainConfig(epochs=10, K=2, M=3, m=2, sigma_s=2.0, **TINY)
    ups = []
    _, hist = train_bspn(recs, [r.saliency for r in recs], cfg,
                         on_update=lambda t, b, bal: ups.append(t))
    assert [u["epoch"] for u in hist["updates"]] == [2, 5] and ups == [1, 2]
    assert [e["iteration_t"] for e in hist["epochs"]] == [0, 0, 1, 1, 1, 2, 2, 2, 2, 2]
    cfg = replace(cfg, sigma_s=0.0, sigma_p=100.0)
    _, hist = train_bspn(recs, [r.saliency for r in recs], cfg)
    assert hist["updates"] == [] and hist["stopped_at_epoch"] == 2


class MemoryCheckpoint:
    def __init__(self):
        self.state, self.epochs = None, []

    def save(self, state, epoch):
        self.state = copy.deepcopy(state)
        self.epochs.append(epoch)

    def load(self):
        return copy.deepcopy(self.state)


def test_killed_run_resumes_to_the_same_model():
    recs = [synth_record(i, n=64) for i in range(3)]
    maps = [r.saliency for r in recs]
    cfg = BSPNTrainConfig(epochs=6, K=2, M=2, m=2, sigma_s=2.0, checkpoint_every=1, **TINY)
    full, hist_full = train_bspn(recs, maps, cfg)
    ck = MemoryCheckpoint()
    train_bspn(recs, maps, replace(cfg, epochs=3), checkpoint=ck)   # "killed" after epoch 3
    resumed, hist = train_bspn(recs, maps, cfg, checkpoint=ck)
    assert ck.epochs == [0, 1, 2, 3, 4, 5]
    for (k, a), b in zip(full.state_dict().items(), resumed.state_dict().values()):
        assert torch.equal(a, b), k
    assert np.array_equal(hist["s_maps"], hist_full["s_maps"])
    assert len(hist["epochs"]) == 6


class PlusDelta(ConstantDelta):
    def __init__(self, d):
        super().__init__()
        self.d = d

    def predict_delta(self, p, s):
        return torch.full_like(s, self.d)


def test_replay_chain_applies_each_snapshot_once_then_the_final_model():
    p = synth_record(0, n=32).normalised_points
    s = np.full(32, 0.3, dtype=np.float32)
    cfg = BSPNTrainConfig(m=5)
    b, hist = iterate_bimanual(PlusDelta(0.05), p, s, cfg, chain=[PlusDelta(0.1), PlusDelta(0.2)])
    assert len(hist) == 3 and np.allclose(b, 0.65)
    b, _ = iterate_bimanual(PlusDelta(0.05), p, s, replace(cfg, iterative=False), chain=[PlusDelta(0.1)])
    assert np.allclose(b, 0.35)                                  # no iteration: one pass of the final model


def test_replayed_snapshots_rebuild_the_trainings_last_s_maps():
    from bigrasp.training.bspn_trainer import chain_from_states
    from bigrasp.training.iterative import replay_chain

    recs = [synth_record(i, n=64, handle_side=(-1) ** i) for i in range(2)]
    cfg = BSPNTrainConfig(epochs=9, K=3, M=2, m=3, sigma_s=2.0, lr=1e-2, **TINY)
    model, hist = train_bspn(recs, [r.saliency for r in recs], cfg)
    assert len(hist["snapshots"]) == len(hist["updates"]) == 3
    chain = chain_from_states(cfg, hist["snapshots"])
    pts = torch.as_tensor(np.stack([r.normalised_points[i] for r, i in zip(recs, hist["point_idx"])]))
    s0 = torch.as_tensor(np.stack([r.saliency[i] for r, i in zip(recs, hist["point_idx"])]))
    sv = s0
    for net in chain:                                            # S^t = B^(t-1) by the update-time models
        sv, _ = replay_chain([], net, pts, sv)
    assert np.allclose(sv.numpy(), hist["s_maps"], atol=1e-5)
