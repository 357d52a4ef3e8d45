"""Batched, differentiable forward kinematics of a ``HandModel`` in torch.

Each revolute joint contributes T_child = T_parent @ T_origin(xyz, rpy) @ Rot(axis, q), the URDF
convention, so link frames equal PyBullet's ``worldLinkFramePosition/Orientation``. The Python loop
runs over the 20 joints, never over poses.
"""
from __future__ import annotations

import numpy as np
import torch

from bigrasp.hands.model import HandModel


def quat_xyzw_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """(B, 4) xyzw (normalised here) -> (B, 3, 3)."""
    q = q / q.norm(dim=-1, keepdim=True)
    x, y, z, w = q.unbind(-1)
    rows = [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
            2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
            2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]
    return torch.stack(rows, -1).reshape(q.shape[:-1] + (3, 3))


def rotation_6d_to_matrix(d6: torch.Tensor) -> torch.Tensor:
    """(B, 6) -> (B, 3, 3) by Gram-Schmidt on two columns (Zhou et al. 2019's continuous rotation)."""
    a, b = d6[..., :3], d6[..., 3:]
    x = a / a.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    b = b - (x * b).sum(-1, keepdim=True) * x
    y = b / b.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    return torch.stack([x, y, torch.cross(x, y, dim=-1)], dim=-1)


def _skew(axis: np.ndarray) -> np.ndarray:
    x, y, z = axis
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _joint_terms(origin_rot: np.ndarray, origin_xyz: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """(3, 4, 4) A, S, C with T_origin @ Rot(axis, q) = A + sin(q) S + (1 - cos(q)) C (Rodrigues)."""
    k = _skew(axis)
    a = np.eye(4)
    a[:3, :3], a[:3, 3] = origin_rot, origin_xyz
    s, c = np.zeros((4, 4)), np.zeros((4, 4))
    s[:3, :3], c[:3, :3] = origin_rot @ k, origin_rot @ k @ k
    return np.stack([a, s, c])


class TorchHand:
    """Tensors of one ``HandModel`` for batched FK and its collision / contact geometry."""

    def __init__(self, model: HandModel, dtype: torch.dtype = torch.float32) -> None:
        self.model, self.dtype = model, dtype
        self.link_names = [lk.name for lk in model.links]
        index = {n: i for i, n in enumerate(self.link_names)}
        self.parent_idx = [index[j.parent] for j in model.joints]
        self.child_idx = [index[j.child] for j in model.joints]
        t = lambda a: torch.as_tensor(np.asarray(a), dtype=dtype)  # noqa: E731
        self.joint_terms = t([_joint_terms(j.rotation, j.xyz, j.axis) for j in model.joints])  # (J, 3, 4, 4)
        # A, S, C of every joint, each (J, 1, 4, 4): broadcast over the poses in ``fk``
        self._a, self._s, self._c = (m[:, None].contiguous() for m in self.joint_terms.unbind(1))
        self.lower, self.upper = t(model.lower), t(model.upper)      # (J,)
        self.cand_link = torch.tensor([index[c.link] for c in model.contact_candidates])
        self.cand_offset = t([c.offset for c in model.contact_candidates])   # (M, 3)
        self.cand_normal = t([c.normal for c in model.contact_candidates])   # (M, 3)
        self.cap_link = torch.tensor([index[c.link] for c in model.capsules])
        self.cap_p0 = t([c.p0 for c in model.capsules])              # (C, 3)
        self.cap_p1 = t([c.p1 for c in model.capsules])              # (C, 3)
        self.cap_radius = t([c.radius for c in model.capsules])      # (C,)
        self.cap_chain = [c.chain for c in model.capsules]
        self.palm_spheres = t(model.palm_spheres)                    # (S, 3)
        self.palm_radius = float(model.palm_sphere_radius)
        self.palm_center = t(model.palm_box_center)
        self.palm_normal = t(model.palm_normal)

    def fk(self, base_pos: torch.Tensor, base_rot: torch.Tensor, joints: torch.Tensor) -> torch.Tensor:
        """base_pos (B, 3), base_rot (B, 3, 3), joints (B, J) -> link frames (B, L, 4, 4)."""
        B = base_pos.shape[0]
        bottom = base_pos.new_tensor([0.0, 0.0, 0.0, 1.0]).expand(B, 1, 4)
        base = torch.cat([torch.cat([base_rot, base_pos[:, :, None]], dim=2), bottom], dim=1)  # (B, 4, 4)
        frames: list[torch.Tensor | None] = [None] * len(self.link_names)
        frames[0] = base
        sin, one_minus_cos = torch.sin(joints), 1.0 - torch.cos(joints)           # (B, J)
        # every joint's local transform A + sin(q) S + (1 - cos(q)) C at once, (J, B, 4, 4): the
        # same operations per element as joint by joint, in a few tensor operations (and their
        # gradients in a few backward nodes); each joint's (B, 4, 4) is contiguous, as before
        local = (self._a + sin.T[:, :, None, None] * self._s + one_minus_cos.T[:, :, None, None] * self._c).unbind(0)
        for i, (p, c) in enumerate(zip(self.parent_idx, self.child_idx)):
            frames[c] = frames[p] @ local[i]
        return torch.stack(frames, dim=1)

    @staticmethod
    def _apply(frames: torch.Tensor, link: torch.Tensor, local: torch.Tensor) -> torch.Tensor:
        f = frames[:, link]                                          # (B, K, 4, 4)
        return (f[..., :3, :3] @ local[..., None]).squeeze(-1) + f[..., :3, 3]

    def candidates(self, frames: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """World contact-candidate points and outward skin normals, each (B, M, 3)."""
        pts = self._apply(frames, self.cand_link, self.cand_offset)
        nrm = (frames[:, self.cand_link, :3, :3] @ self.cand_normal[..., None]).squeeze(-1)
        return pts, nrm

    def capsules(self, frames: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """World capsule segment endpoints p0, p1 (B, C, 3); radii are ``self.cap_radius``."""
        return self._apply(frames, self.cap_link, self.cap_p0), self._apply(frames, self.cap_link, self.cap_p1)

    def palm_sphere_centers(self, frames: torch.Tensor) -> torch.Tensor:
        """(B, S, 3) world centres of the spheres that fill the palm box."""
        f = frames[:, 0]
        return self.palm_spheres @ f[:, :3, :3].transpose(1, 2) + f[:, None, :3, 3]

    def palm_pose(self, frames: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """World palm-box centre (B, 3) and palm normal (B, 3)."""
        f = frames[:, 0]
        return (f[:, :3, :3] @ self.palm_center) + f[:, :3, 3], f[:, :3, :3] @ self.palm_normal


def forward_kinematics(model: HandModel, base_pos: torch.Tensor, base_quat: torch.Tensor,
                       joints: torch.Tensor, hand: TorchHand | None = None) -> dict[str, torch.Tensor]:
    """World frame (B, 4, 4) of every link, by name; base_quat is xyzw (PyBullet order)."""
    hand = hand or TorchHand(model, base_pos.dtype)
    frames = hand.fk(base_pos, quat_xyzw_to_matrix(base_quat), joints)
    return {name: frames[:, i] for i, name in enumerate(hand.link_names)}
