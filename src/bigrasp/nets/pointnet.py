"""PointNet building blocks (Qi et al. 2017) shared by CM, BSPN, BCPN and the refinement MLP.

The per-point MLPs run **channels-last** as ``nn.Linear`` over ``(B*N, C)`` so every layer is one
large GEMM (a 1x1 Conv1d over ``(B, C, N)`` is the same maths but far slower on CPU). The fast
interface is ``PointNetEncoder.encode`` / ``PointNetDecoder.decode`` on ``(B, N, C)`` tensors;
``forward`` keeps the channels-first ``(B, C, N)`` contract for callers that prefer it.
"""
from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

ENCODER_WIDTHS = (64, 128, 128, 256, 1024)
DECODER_WIDTHS = (512, 256, 128)


class PointBatchNorm(nn.BatchNorm1d):
    """BatchNorm over all points of the batch for channels-last ``(..., C)`` input. The fast
    paths pass ``(B*N, C)`` already: the output is then not a view, so the in-place ReLU after
    it does not force a full copy in backward (autograd's CopySlices)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.dim() == 2:
            return super().forward(x)
        return super().forward(x.reshape(-1, x.shape[-1])).reshape(x.shape)


NORM_KINDS = ("layer", "batch", "none")
DEFAULT_NORM = "batch"


def norm_layer(kind: str, channels: int) -> nn.Module | None:
    """Channels-last normalisation. "batch" (default, PointNet's choice) converges fastest in
    our tiny fits; its running statistics are re-estimated after training
    (:func:`recalibrate_batchnorm`). Caveat: with a batch of ONE object, BatchNorm after the
    decoder's first layer subtracts the per-object constant global term, so train batches of
    >= 2 objects. "layer" normalises each point over its channels: batch-independent (train
    and eval agree by construction) but slower to fit here."""
    if kind == "layer":
        return nn.LayerNorm(channels)
    if kind == "batch":
        return PointBatchNorm(channels)
    if kind == "none":
        return None
    raise ValueError(f"norm must be one of {NORM_KINDS}, got {kind!r}")


def shared_mlp(widths: Sequence[int], *, last_activation: bool = True, norm: bool | str = True,
               channels_last: bool = False) -> nn.Sequential:
    """Per-point MLP, widths = (in, h1, ..., out). ``channels_last=True``: ``nn.Linear`` layers on
    ``(..., C)`` with ``norm`` one of :data:`NORM_KINDS` (True = :data:`DEFAULT_NORM`);
    otherwise 1x1 ``nn.Conv1d`` layers on ``(B, C, N)`` with BatchNorm when ``norm``."""
    layers: list[nn.Module] = []
    kind = DEFAULT_NORM if norm is True else ("none" if norm is False else norm)
    for i, (a, b) in enumerate(zip(widths[:-1], widths[1:])):
        layers.append(nn.Linear(a, b) if channels_last else nn.Conv1d(a, b, 1))
        if i < len(widths) - 2 or last_activation:
            if channels_last:
                layer = norm_layer(kind, b)
                layers += [layer] if layer is not None else []
            elif kind != "none":
                layers.append(nn.BatchNorm1d(b))
            layers.append(nn.ReLU(inplace=True))
    return nn.Sequential(*layers)


class PointNetEncoder(nn.Module):
    """5-layer per-point MLP (64, 128, 128, 256, 1024), max-pooled into a global feature that is
    replicated N times and concatenated with the first layer's 64-d feature (the paper's "add
    local geometric information", Sec. 3.2). ``out_channels`` = 64 + 1024."""

    def __init__(self, in_channels: int, widths: Sequence[int] = ENCODER_WIDTHS,
                 norm: str = DEFAULT_NORM) -> None:
        super().__init__()
        self.in_channels = in_channels
        self.widths = tuple(widths)
        self.first = shared_mlp([in_channels, widths[0]], channels_last=True, norm=norm)
        self.rest = shared_mlp(list(widths), channels_last=True, norm=norm)  # the other 4 layers
        self.local_channels = widths[0]
        self.global_channels = widths[-1]
        self.out_channels = widths[0] + widths[-1]

    def encode(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``x`` (B, N, C_in) -> (local (B, N, 64), global (B, 1024)); the replication is left to
        the decoder, which never materialises the (B, N, 1088) concatenation."""
        b, n, c = x.shape
        local = self.first(x.reshape(b * n, c))                 # (B*N, 64)
        feat = self.rest(local).view(b, n, -1)                  # (B, N, 1024)
        glob = feat.amax(dim=1)                                 # (B, 1024)
        return local.view(b, n, -1), glob

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Channels-first: ``x`` (B, C_in, N) -> (B, 64 + 1024, N)."""
        local, glob = self.encode(x.transpose(1, 2))
        n = local.shape[1]
        return torch.cat([local, glob[:, None, :].expand(-1, n, -1)], dim=2).transpose(1, 2)

    def flops_per_point(self) -> int:
        """Forward multiply-add FLOPs (2 per MAC) of the per-point GEMMs."""
        w = (self.in_channels, *self.widths)
        return 2 * sum(a * b for a, b in zip(w[:-1], w[1:]))


class PointNetDecoder(nn.Module):
    """4-layer per-point head (in -> 512 -> 256 -> 128 -> out) on the encoder's (local | global)
    feature. ``decode`` applies the first layer split as W_l·local + W_g·global: identical to the
    layer on the concatenation, but the global half is computed once per object, not per point."""

    def __init__(self, in_channels: int, out_channels: int,
                 widths: Sequence[int] = DECODER_WIDTHS, norm: str = DEFAULT_NORM) -> None:
        super().__init__()
        self.in_channels, self.out_channels, self.widths = in_channels, out_channels, tuple(widths)
        self.first = nn.Linear(in_channels, widths[0])
        first_norm = norm_layer(norm, widths[0])
        self.first_act = nn.Sequential(*([first_norm] if first_norm else []), nn.ReLU(inplace=True))
        self.rest = shared_mlp([*widths, out_channels], last_activation=False, channels_last=True,
                               norm=norm)

    def decode(self, local: torch.Tensor, glob: torch.Tensor) -> torch.Tensor:
        """``local`` (B, N, C_l), ``glob`` (B, C_g) with C_l + C_g = in_channels -> (B, N, out)."""
        c_l = local.shape[-1]
        w_l, w_g = self.first.weight[:, :c_l], self.first.weight[:, c_l:]
        b, n, _ = local.shape
        g = glob @ w_g.T + self.first.bias                      # (B, 512), once per object
        h = (local.reshape(b * n, c_l) @ w_l.T).view(b, n, -1) + g[:, None, :]  # (B, N, 512)
        out = self.rest(self.first_act(h.view(b * n, -1)))      # (B*N, out)
        return out.view(b, n, -1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Channels-first: ``x`` (B, C, N) -> (B, out, N)."""
        h = self.first_act(self.first(x.transpose(1, 2)))
        return self.rest(h).transpose(1, 2)

    def flops_per_point(self, local_channels: int) -> int:
        """Forward FLOPs per point of ``decode`` (the per-object global half excluded)."""
        w = (local_channels, *self.widths, self.out_channels)
        return 2 * sum(a * b for a, b in zip(w[:-1], w[1:]))

    def flops_per_object(self, local_channels: int) -> int:
        return 2 * (self.in_channels - local_channels) * self.widths[0]


@torch.no_grad()
def recalibrate_batchnorm(model: nn.Module, batches) -> None:
    """Re-estimate every BatchNorm's running statistics as the exact average over ``batches``
    (an iterable of argument tuples for ``model``), under the current weights.

    Short or fast-moving fits leave the momentum-averaged running statistics far from those
    of the final weights, and eval mode then differs from train mode (seen on tiny fits:
    100 % vs 56 % accuracy). Called at the end of training and before maps are predicted
    for the iteration."""
    norms = [m for m in model.modules() if isinstance(m, nn.modules.batchnorm._BatchNorm)]
    if not norms:
        return
    saved = [(m.momentum, m.training) for m in norms]
    for m in norms:
        m.reset_running_stats()
        m.momentum = None                      # cumulative average over the batches
    was_training = model.training
    model.train()
    for args in batches:
        model(*args)
    model.train(was_training)
    for m, (momentum, _) in zip(norms, saved):
        m.momentum = momentum
