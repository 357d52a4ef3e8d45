"""How hard a simulated hand may grip: per-joint torque bounds and closing targets, shared by the
PyBullet lift test and its MuJoCo second opinion (``bigrasp.sim.mujoco_lift``).

A human hand, not a vice. Each flexion joint may exert at most the torque that puts
``fingertip_force`` newtons on the fingertip through its own lever: the distance from the joint to
the tip of its chain. For the 19 cm hand and the 8 N default (``LiftConfig.fingertip_force``) that is
0.74 N m at the index MCP, 0.36 N m at its PIP and 0.15 N m at its DIP. People lift a 0.2-0.8 kg
object with a grip of 2-10 N per digit and a safety margin of 10-40 % over the slip force
(Westling & Johansson 1984, Exp. Brain Res. 53:277); their maximal fingertip force is about 40 N
(index), so 8 N is a firm grip at a fifth of the maximum.
Abduction joints only hold their angle, with ``abduction_share`` of the MCP's torque.

Closing targets follow DexGraspNet's validator: every flexion joint closes by the same angle
``delta`` so that the tip of its chain moves ``close_depth`` further inward (``delta = close_depth
/ sum of the chain's levers``), never closer than ``limit_margin`` to a joint limit: the force
comes from the bounded torque meeting the object, not from a joint pressed into its stop.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bigrasp.hands.model import HandModel


@dataclass(frozen=True)
class GripLimits:
    torque: np.ndarray        # (J,) N m per joint, the motor bound
    lever: np.ndarray         # (J,) m from each joint to the tip of its chain (abduction: the finger's length)
    chain: np.ndarray         # (J,) chain index (0..4) of each joint
    flexion: np.ndarray       # (J,) bool


def joint_levers(model: HandModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lever (J,), chain index (J,), flexion mask (J,)) of the hand's joints in model order.

    A chain is abduction joint -> flexion joints; the lever of a flexion joint is the sum of the
    lengths of the segments after it (its distance to the tip when the finger is straight)."""
    caps = {c.link: float(np.linalg.norm(c.p1 - c.p0)) for c in model.capsules}
    tips = {c.link: float(c.radius) for c in model.capsules}    # the distal capsule's cap ends at the tip
    n = len(model.joints)
    lever, chain, flex = np.zeros(n), np.zeros(n, dtype=int), np.zeros(n, dtype=bool)
    children: dict[str, list[int]] = {}
    for i, j in enumerate(model.joints):
        children.setdefault(j.parent, []).append(i)

    def below(link: str) -> float:        # length of the longest path of segments from link's joints on
        kids = children.get(link, [])
        if not kids:
            return tips.get(link, 0.0)
        return max(caps.get(model.joints[i].child, 0.0) + below(model.joints[i].child) for i in kids)

    chain_of: dict[str, int] = {}
    for i, j in enumerate(model.joints):
        root = j.parent == model.base_link
        if root:
            chain_of[j.child] = len(set(chain_of.values()))
        c = chain_of[j.parent] if not root else chain_of[j.child]
        chain_of[j.child] = c
        chain[i] = c
        flex[i] = not j.name.endswith("_abd")
        lever[i] = caps.get(j.child, 0.0) + below(j.child)
    return lever, chain, flex


def grip_limits(model: HandModel, fingertip_force: float, abduction_share: float = 0.5) -> GripLimits:
    """Per-joint torque bounds (see the module docstring)."""
    lever, chain, flex = joint_levers(model)
    torque = fingertip_force * lever
    for c in np.unique(chain):   # abduction joints: a share of their chain's first flexion torque
        idx = np.flatnonzero(chain == c)
        first = idx[flex[idx]][0] if flex[idx].any() else idx[0]
        torque[idx[~flex[idx]]] = abduction_share * fingertip_force * lever[first]
    return GripLimits(torque, lever, chain, flex)


def closing_targets(q: np.ndarray, limits: GripLimits, lo: np.ndarray, hi: np.ndarray, close_depth: float,
                    limit_margin: float) -> np.ndarray:
    """(J,) position targets: the optimised angles with each flexion joint closed by its chain's
    ``delta`` (the tip moves ``close_depth`` inward), every target at least ``limit_margin`` (or a
    tenth of the joint's range, if less) from both limits (a pose already past that is pulled back)."""
    q = np.asarray(q, float).reshape(-1)
    out = q.copy()
    for c in np.unique(limits.chain):
        idx = np.flatnonzero((limits.chain == c) & limits.flexion)
        if len(idx):
            out[idx] += close_depth / max(float(limits.lever[idx].sum()), 1e-6)
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    span = np.where(np.isfinite(hi - lo), hi - lo, np.inf)
    margin = np.minimum(limit_margin, 0.1 * span)     # a short (e.g. sliding, metres) range keeps a tenth of it
    lo_m, hi_m = lo + margin, hi - margin
    return np.minimum(np.maximum(out, np.minimum(lo_m, hi_m)), np.maximum(lo_m, hi_m))
