"""Training loop of BSPN with the iterative learning strategy (paper Sec. 3.2, Eq. 8)."""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from bigrasp import losses as L
from bigrasp.errors import InputError
from bigrasp.nets.bspn import BSPN, BSPNOutput, bimanual_map
from bigrasp.nets.pointnet import (DECODER_WIDTHS, DEFAULT_NORM, ENCODER_WIDTHS,
                                  recalibrate_batchnorm)
from bigrasp.training.correspondence import build_correspondences, pack_correspondences
from bigrasp.training.iterative import IterationState, maybe_update, stop_metrics
from bigrasp.configs import require_positive, require_unit


@dataclass
class BSPNTrainConfig:
    """Defaults are the paper's values (K/M for mug and tool; pot/pan use K=1500, M=250) except
    L_a1's reading (``la1_mode``, ``la1_norm``, and λ1 with it; see docs/readings.md). The paper gives no
    epoch count, lr or m: 3000 epochs, Adam 1e-3 and m=5 are our choices."""

    epochs: int = 3000
    lr: float = 1e-3
    batch_size: int = 8
    n_points: int = 5000
    w1: float = 1.0
    w2: float = 1.0
    w3: float = 2.0
    lambda1: float = 0.5         # the paper's 1.0 goes with la1_norm="points" (see docs/readings.md)
    lambda2: float = 1.5
    K: int = 2000                # first epoch of the iteration phase
    M: int = 200                 # period of S updates, in epochs
    m: int = 5                   # most S updates
    sigma_s: float = 0.8
    sigma_p: float = 0.12
    gt_per_point: int = 1000     # GT correspondence vectors per labelled point (Sec. 4.1)
    balance_temperature: float = 0.2   # softmax temperature of the soft argmax in L_p (see docs/readings.md)
    la1_mode: str = "lift"       # Eq. 4 reading: "lift" (default) or "symmetric" (as printed)
    la1_norm: str = "partnered"  # Eq. 4's mean: "partnered" (default) or "points" (1/N, as printed)
    enc_widths: tuple[int, ...] = ENCODER_WIDTHS
    dec_widths: tuple[int, ...] = DECODER_WIDTHS
    norm: str = DEFAULT_NORM     # per-point normalisation: "layer" | "batch" | "none"
    canonical_yaw: bool = True   # see bigrasp.nets.yaw
    seed: int = 0
    checkpoint_every: int = 10
    # ablation switches (paper Sec. 4.2)
    variant_vectors_only: bool = False   # baseline 1
    gt_vectors: str = "both"             # "right_only": baseline 2
    use_la2: bool = True                 # False: baseline 3
    la2_psi: bool = True                 # False: baseline 4
    iterative: bool = True               # False: baseline 5
    use_lp: bool = True                  # False: baseline 6

    def validate(self) -> None:
        require_positive(self, "train.bspn", ('epochs', 'batch_size', 'lr', 'n_points', 'M'))
        require_positive(self, "train.bspn", ('m', 'gt_per_point', 'balance_temperature'))
        require_positive(self, "train.bspn", ('K', 'lambda1', 'lambda2', 'w1', 'w2', 'w3', 'sigma_p', 'seed'),
                         allow_zero=True)
        require_unit(self, "train.bspn", ('sigma_s',))
        for name, allowed in (("la1_mode", L.LA1_MODES), ("la1_norm", L.LA1_NORMS), ("gt_vectors", GT_VECTORS)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"train.bspn.{name} must be one of {', '.join(allowed)}, got {getattr(self, name)!r}")


GT_VECTORS = ("both", "right_only")


@dataclass
class TrainingSet:
    points: torch.Tensor     # (O, N, 3) normalised
    labels: torch.Tensor     # (O, N)
    s0: torch.Tensor         # (O, N) initial single-hand saliency
    corr: list               # per object CorrespondenceSet
    point_idx: np.ndarray    # (O, N) indices into each record's points


def prepare_training_set(records: Sequence, saliency_maps: Sequence, cfg: BSPNTrainConfig
                         ) -> TrainingSet:
    """Subsample every object to ``cfg.n_points`` (a sorted random subset, fixed per object and
    seed; all points in their order when it has exactly n_points; with replacement when it has
    fewer) and build its GT correspondence sets. ``point_idx`` maps back to the record."""
    if len(records) == 0 or len(records) != len(saliency_maps):
        raise InputError("records", f"need one saliency map per record, got {len(records)} "
                                    f"records and {len(saliency_maps)} maps")
    if cfg.gt_vectors not in GT_VECTORS:
        raise InputError("gt_vectors", f"must be 'both' or 'right_only', got {cfg.gt_vectors!r}")
    pts, labs, ss, corr, idxs = [], [], [], [], []
    for k, (rec, s) in enumerate(zip(records, saliency_maps)):
        s = np.asarray(s, dtype=np.float32)
        if s.shape != (rec.n_points,):
            raise InputError(rec.id, f"saliency map has shape {s.shape}, expected ({rec.n_points},)")
        rng = np.random.default_rng([cfg.seed, k])
        idx = (np.arange(rec.n_points) if rec.n_points == cfg.n_points else
               np.sort(rng.choice(rec.n_points, cfg.n_points, replace=rec.n_points < cfg.n_points)))
        labels = np.asarray(rec.labels)[idx]
        pts.append(rec.normalised_points[idx])
        labs.append(labels)
        ss.append(s[idx])
        idxs.append(idx)
        corr.append(build_correspondences(labels, max_per_point=cfg.gt_per_point,
                                          right_only=cfg.gt_vectors == "right_only",
                                          seed=cfg.seed + k))
    return TrainingSet(torch.as_tensor(np.stack(pts)), torch.as_tensor(np.stack(labs)),
                       torch.as_tensor(np.stack(ss)), corr, np.stack(idxs))


def chain_from_states(cfg: BSPNTrainConfig, states) -> list[BSPN]:
    """The update-time snapshots as eval-mode networks (see ``replay_chain``)."""
    nets = []
    for st in states or []:
        net = build_bspn(cfg)
        net.load_state_dict(st)
        nets.append(net.eval())
    return nets


def build_bspn(cfg: BSPNTrainConfig) -> BSPN:
    torch.manual_seed(cfg.seed)
    return BSPN(enc_widths=cfg.enc_widths, dec_widths=cfg.dec_widths, norm=cfg.norm,
                canonical_yaw=cfg.canonical_yaw)


def bspn_loss_terms(out: BSPNOutput, points: torch.Tensor, labels: torch.Tensor,
                    s: torch.Tensor, packed, cfg: BSPNTrainConfig, psi: str
                    ) -> dict[str, torch.Tensor]:
    """L_c, L_a, L_p and L_total (Eqs. 3-8) of one batch under ``cfg``'s ablation switches."""
    gt = packed.vectors(points)
    l_c = L.correspondence_loss(out.v, gt, packed.valid, packed.batch_idx, packed.query_idx)
    zero = out.v.new_zeros(())
    if cfg.variant_vectors_only:
        return {"l_c": l_c, "l_a": zero, "l_p": zero, "total": cfg.w1 * l_c}
    partners = L.find_partners(points, out.v.detach(), labels)
    l_a = L.adjustment_loss(out.b, s, labels, partners, psi=psi, lambda1=cfg.lambda1,
                            lambda2=cfg.lambda2, use_la2=cfg.use_la2,
                            la1_mode=cfg.la1_mode, la1_norm=cfg.la1_norm)
    l_p = (L.physics_balance_loss(points, out.b, labels, temperature=cfg.balance_temperature)
           if cfg.use_lp else zero)
    total = L.total_loss(l_c, l_a, l_p, w1=cfg.w1, w2=cfg.w2, w3=cfg.w3)
    return {"l_c": l_c, "l_a": l_a, "l_p": l_p, "total": total}


def current_psi(cfg: BSPNTrainConfig, state: IterationState) -> str:
    if not cfg.la2_psi:
        return "none"
    return "iteration" if state.t > 0 else "base"


def run_model(model: BSPN, points: torch.Tensor, s: torch.Tensor, vectors_only: bool
              ) -> BSPNOutput:
    if vectors_only:  # baseline 1 trains E1 -> D3 alone
        v = model.predict_vectors(points, s)
        return BSPNOutput(v=v, delta=torch.zeros_like(s), b=s)
    return model(points, s)


def train_epoch(model, opt, data: TrainingSet, s_maps: torch.Tensor, cfg: BSPNTrainConfig,
                epoch: int, psi: str) -> dict[str, float]:
    """One pass over the objects in a seeded order; returns the epoch's mean loss terms and
    the stop metrics of the (train-mode, clamped) B the losses saw -- free, unlike an extra
    eval pass."""
    model.train()
    order = np.random.default_rng([cfg.seed, epoch, 7]).permutation(data.points.shape[0])
    sums: dict[str, float] = {}
    b_seen = s_maps.clone()                                         # (O, N)
    batches = [order[i:i + cfg.batch_size] for i in range(0, order.size, cfg.batch_size)]
    for idx in batches:
        p, lab, s = data.points[idx], data.labels[idx], s_maps[idx]
        packed = pack_correspondences([data.corr[i] for i in idx])
        out = run_model(model, p, s, cfg.variant_vectors_only)
        terms = bspn_loss_terms(out, p, lab, s, packed, cfg, psi)
        opt.zero_grad(set_to_none=True)
        terms["total"].backward()
        opt.step()
        b_seen[idx] = out.b.detach().clamp(0.0, 1.0)
        for k, v in terms.items():
            sums[k] = sums.get(k, 0.0) + float(v.detach()) / len(batches)
    if not cfg.variant_vectors_only:
        sums["mean_labelled_b"], sums["balance"] = stop_metrics(data.points, b_seen, data.labels)
    return sums


def object_batches(data: TrainingSet, s_maps: torch.Tensor, size: int) -> list[tuple]:
    """(points, S) batches of all training objects in order."""
    return [(data.points[i:i + size], s_maps[i:i + size])
            for i in range(0, s_maps.shape[0], size)]


@torch.no_grad()
def predict_maps(model: BSPN, data: TrainingSet, s_maps: torch.Tensor, cfg: BSPNTrainConfig
                 ) -> torch.Tensor:
    """Clamped B of every training object under the current model (eval mode, BatchNorm
    statistics re-estimated for the current weights first)."""
    recalibrate_batchnorm(model, object_batches(data, s_maps, cfg.batch_size))
    model.eval()
    batches = object_batches(data, s_maps, cfg.batch_size)
    return torch.cat([bimanual_map(s, model.predict_delta(p, s)) for p, s in batches])


def train_bspn(records: Sequence, saliency_maps: Sequence, cfg: BSPNTrainConfig, *,
               on_epoch: Callable[[int, dict], None] | None = None,
               on_update: Callable[[int, float, float], None] | None = None,
               checkpoint=None) -> tuple[BSPN, dict]:
    """Train BSPN on ``records`` with input single-hand maps ``saliency_maps`` (each (N,)).

    ``checkpoint`` (optional) has ``save(state, epoch)`` / ``load() -> state | None``; a killed
    run resumes from the last saved epoch and, being seeded per epoch, continues exactly as an
    uninterrupted run would. Returns (model, history) with history keys "epochs" (per-epoch
    metrics), "updates" (iteration updates), "stopped" and "s_maps" (final S, (O, n_points)).
    """
    data = prepare_training_set(records, saliency_maps, cfg)
    model = build_bspn(cfg)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    s_maps, state = data.s0.clone(), IterationState()
    history: dict = {"epochs": [], "updates": [], "snapshots": [], "stopped": False}
    start = 0
    saved = checkpoint.load() if checkpoint is not None else None
    if saved is not None:
        model.load_state_dict(saved["model"])
        opt.load_state_dict(saved["optimizer"])
        start, s_maps = int(saved["epoch"]), saved["s_maps"].clone()
        state = IterationState(t=int(saved["iteration_t"]), stopped=bool(saved["stopped"]))
        history = saved["history"]
    for epoch in range(start, cfg.epochs):
        s_maps = _iteration_step(model, data, s_maps, cfg, epoch, state, history, on_update)
        metrics = train_epoch(model, opt, data, s_maps, cfg, epoch, current_psi(cfg, state))
        metrics["iteration_t"] = float(state.t)
        history["epochs"].append(metrics)
        if on_epoch is not None:
            on_epoch(epoch, metrics)
        if checkpoint is not None and ((epoch + 1) % cfg.checkpoint_every == 0
                                       or epoch + 1 == cfg.epochs):
            checkpoint.save(_state(model, opt, epoch + 1, s_maps, state, history), epoch)
    recalibrate_batchnorm(model, object_batches(data, s_maps, cfg.batch_size))
    history["s_maps"], history["point_idx"] = s_maps.numpy(force=True), data.point_idx
    return model, history


def _iteration_step(model, data, s_maps, cfg, epoch, state, history, on_update):
    """Apply the schedule at the start of ``epoch``; returns the (possibly new) S maps."""
    if cfg.variant_vectors_only:
        return s_maps
    seen: dict = {}

    def propose():
        b = predict_maps(model, data, s_maps, cfg)
        seen["mean_b"], seen["balance"] = stop_metrics(data.points, b, data.labels)
        return b, seen["mean_b"], seen["balance"]

    new = maybe_update(epoch, state, cfg, propose)
    if new is None:
        if state.stopped and not history["stopped"]:
            history["stopped"] = True
            history["stopped_at_epoch"] = epoch
        return s_maps
    # the model that computed S^t (BatchNorm just recalibrated), replayed at inference
    history["snapshots"].append({k: v.detach().clone() for k, v in model.state_dict().items()})
    history["updates"].append({"epoch": epoch, "t": state.t, **seen})
    if on_update is not None:
        on_update(state.t, seen["mean_b"], seen["balance"])
    return new


def _state(model, opt, next_epoch, s_maps, state: IterationState, history) -> dict:
    return {"model": model.state_dict(), "optimizer": opt.state_dict(), "epoch": next_epoch,
            "s_maps": s_maps.clone(), "iteration_t": state.t, "stopped": state.stopped,
            "history": history}
