"""Canonical yaw: the networks' view of an object turned about the gravity axis so that its
saliency points the same way on every object.

Why: a PointNet is not rotation invariant, and handles sit at any azimuth (every generated mug
has a random handle azimuth; a user's scan comes in whatever yaw it was scanned). With a few
training objects per category (paper Sec. 4.1: 15 in all) the networks cannot learn every
azimuth. Measured on the default quick dataset (CM, 300 epochs): right-hand coverage S >= 0.7 on
test mugs 0.15 without, 0.43 with this frame; over all test objects 0.55 -> 0.60.

The frame: rotate about z (through the centre of mass, the normalised frame's origin) so that the
saliency-weighted horizontal centroid, weights ``clamp(s, 0, 1) ** power``, lies on +x. Only a
rotation about the vertical, so gravity, the balance distance of Eq. (7) and every per-point
label or score are unchanged; per-point outputs need no transform back, vector outputs (BSPN's
V) are rotated back. The angle is computed without gradient from a map the network is given (S°
for CM, S for BSPN and for BCPN), so training and inference see the same frame by construction.
When the weighted centroid sits on the axis (a rotationally symmetric map) the angle is 0.
"""
from __future__ import annotations

import torch

YAW_POWER = 4.0
_EPS = 1e-8


@torch.no_grad()
def yaw_cos_sin(points: torch.Tensor, weights: torch.Tensor, power: float = YAW_POWER
                ) -> torch.Tensor:
    """(cos θ, sin θ) of the weighted horizontal centroid's azimuth θ. ``points`` (B, N, 3),
    ``weights`` (B, N) -> (B, 2)."""
    w = weights.detach().clamp(0.0, 1.0).to(points.dtype) ** power          # (B, N)
    xy = (w[..., None] * points.detach()[..., :2]).sum(1)                   # (B, 2)
    norm = xy.norm(dim=1, keepdim=True)                                     # (B, 1)
    unit = torch.tensor([1.0, 0.0], dtype=points.dtype, device=points.device)
    return torch.where(norm > _EPS, xy / norm.clamp(min=_EPS), unit)


def to_canonical(points: torch.Tensor, cs: torch.Tensor) -> torch.Tensor:
    """Rotate by -θ about z: the weighted centroid goes to +x. (B, N, 3), (B, 2) -> (B, N, 3)."""
    c, s = cs[:, None, 0], cs[:, None, 1]                                   # (B, 1)
    x, y = points[..., 0], points[..., 1]
    return torch.stack([c * x + s * y, -s * x + c * y, points[..., 2]], dim=-1)


def from_canonical(vectors: torch.Tensor, cs: torch.Tensor | None) -> torch.Tensor:
    """Rotate by +θ about z (inverse of :func:`to_canonical`). (B, N, 3), (B, 2) -> (B, N, 3);
    ``cs`` None (no frame, see :func:`canonical_points`): the vectors unchanged."""
    return vectors if cs is None else to_canonical(vectors, cs * cs.new_tensor([1.0, -1.0]))


def canonical_points(points: torch.Tensor, weights: torch.Tensor, enabled: bool = True
                     ) -> tuple[torch.Tensor, torch.Tensor | None]:
    """(points in the canonical yaw frame, (cos, sin) to undo it), or the points unchanged and
    ``None`` when ``enabled`` is False."""
    if not enabled:
        return points, None
    cs = yaw_cos_sin(points, weights)
    return to_canonical(points, cs), cs
