"""Kinematic hand placement before the lift test's physics: clear initial penetration, then a
guarded approach, as GraspIt!'s "approach to contact" before its autograsp.

The optimiser's hands often sit a few millimetres inside the object (its surface is a point
sample, the simulator's a convex decomposition). Started there, PyBullet's contact solver shoves the
object away and tips it. ``clear_hand`` instead moves the hand base (with its fingers preshaped)
along the approach direction, without stepping the simulation: back until every hand link is at
least ``clearance`` from the object, or, if already clear, forward up to ``max_advance`` until the
next step would come closer than ``clearance``.
"""
from __future__ import annotations

import numpy as np
import pybullet as p
from scipy.spatial.transform import Rotation

from bigrasp.sim import scene


def palm_normal(quaternion) -> np.ndarray:
    """(3,) world direction of the hand base's local +z (the palm normal of ``bigrasp.hands``)."""
    return Rotation.from_quat(np.asarray(quaternion, float)).apply([0.0, 0.0, 1.0])


def min_distance(cid: int, body: int, others: list[int], reach: float) -> float:
    """Smallest signed distance between ``body`` and any of ``others`` (negative = penetration);
    ``reach`` if nothing is within ``reach``."""
    d = [c[8] for o in others for c in p.getClosestPoints(body, o, reach, physicsClientId=cid)]
    return float(min(d)) if d else float(reach)


def clear_hand(cid: int, hand: scene.SimHand, position: np.ndarray, direction: np.ndarray,
               others: list[int], clearance: float, step: float = 0.001, max_back: float = 0.04,
               max_advance: float = 0.01) -> np.ndarray:
    """The base position on the line ``position + t * direction`` (t in [-max_back, max_advance])
    nearest ``position`` at which the hand keeps ``clearance`` from ``others``; the hand is left
    there. If no such t exists, the farthest back position."""
    reach = clearance + 2 * step

    def dist_at(t: float) -> float:
        scene.place_base(cid, hand.body, position + t * direction, hand.orientation)
        return min_distance(cid, hand.body, others, reach)

    t = 0.0
    if dist_at(t) < clearance:
        while t > -max_back and dist_at(t) < clearance:
            t -= step
    else:
        while t + step <= max_advance and dist_at(t + step) >= clearance:
            t += step
    final = position + t * direction
    scene.place_base(cid, hand.body, final, hand.orientation)
    return final


def preshape(q: np.ndarray, mask: np.ndarray, fraction: float, lo, hi) -> np.ndarray:
    """Joint angles (J,): the flexion joints (``mask``) at ``fraction`` of their optimised angles, the
    others (abduction) at their optimised angles."""
    q = np.asarray(q, float)
    mask = np.asarray(mask, bool).reshape(-1)
    return np.clip(np.where(mask, fraction * q, q), lo, hi)


def closing_target(q: np.ndarray, mask: np.ndarray, lo, hi) -> np.ndarray:
    """Position-control targets (J,) of the autograsp: flexion joints at their upper (closed) limit,
    abduction joints at the optimised angles. With a limited motor force the fingers stop where the
    object blocks them."""
    q = np.asarray(q, float)
    mask = np.asarray(mask, bool).reshape(-1)
    hi_f = np.where(np.isfinite(hi), hi, q + 1.0)
    return np.clip(np.where(mask, hi_f, q), lo, hi)
