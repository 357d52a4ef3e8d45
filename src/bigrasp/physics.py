"""Physical balance: the distance of a two-hand contact midpoint from the gravity line.

Paper Eq. (7): L_p = D(x_c - p_center, G), the Euclidean distance from the relative midpoint to the
straight line G through the centre of mass along gravity. With gravity along -z this is the
horizontal (x, y) norm of ``x_c - p_center``. Works for numpy arrays and torch tensors.
"""
from __future__ import annotations

import numpy as np
import torch

GRAVITY_DIR = np.array([0.0, 0.0, -1.0])


def balance_distance(x_left, x_right, center=None, gravity=GRAVITY_DIR):
    """Distance from the midpoint of ``x_left`` and ``x_right`` (..., 3) to the line through ``center``
    along ``gravity``. ``center`` defaults to the origin (the normalised frame's p_center)."""
    lib = torch if isinstance(x_left, torch.Tensor) else np
    mid = (x_left + x_right) / 2.0                          # (..., 3)
    if center is not None:
        mid = mid - (lib.as_tensor(center, dtype=mid.dtype) if lib is torch else np.asarray(center))
    g = np.asarray(gravity, dtype=np.float64)
    g = g / np.linalg.norm(g)
    g = torch.as_tensor(g, dtype=mid.dtype, device=mid.device) if lib is torch else g
    along = (mid * g).sum(-1, keepdims=True) if lib is np else (mid * g).sum(-1, keepdim=True)
    perp = mid - along * g                                  # (..., 3) component off the line
    if lib is torch:
        # eps keeps the gradient finite when the midpoint sits exactly on the line
        return torch.sqrt((perp * perp).sum(-1) + 1e-12)
    return np.sqrt((perp * perp).sum(-1))
