"""Can the contacts hold the object up? The grip that gravity asks of a contact set, by linear programming.

Q1 (``quality``) asks whether contacts resist *every* wrench direction; a lift asks less and more:
the contacts must carry the object's weight (and the small pushes of the lift) with the bounded
force that fingers and palms can press. For contact points p_i with inward unit normals n_i and
linearised Coulomb cones (edges e_ij = n_i + mu t_ij, normal component 1), the LP

    minimise t   subject to   sum_ij lambda_ij (e_ij, (p_i - c) x e_ij / rho) = w,
                              sum_j lambda_ij <= t for every contact i,   lambda >= 0

finds the smallest largest normal force t (in object weights) with which the contacts balance the
wrench w = (-g direction, 0) of the weight about the centre of mass c. Infeasible (no contact
set can carry it: contacts all on one side, or all below) gives inf. ``required_grip`` takes the
worst over the weight tilted by ``tilt_deg`` in four directions (the accelerations of a lift).
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import linprog

from bigrasp.grasp.quality import friction_cone_edges


def contact_wrenches(points, inward_normals, center, *, mu: float = 0.5, n_edges: int = 8,
                     torque_scale: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The LPs' balance matrix of contacts ``points`` (k, 3) with inward normals (k, 3): (6, k m)
    columns (force, torque about ``center`` over the torque scale, default the farthest arm) of
    each contact's ``n_edges`` friction-cone edges (normal component 1), and the (k, k m) rows that
    sum each contact's edge weights into its normal force."""
    p = np.asarray(points, float).reshape(-1, 3)
    n = np.asarray(inward_normals, float).reshape(-1, 3)
    n = n / np.clip(np.linalg.norm(n, axis=1, keepdims=True), 1e-12, None)
    arms = p - np.asarray(center, float).reshape(3)
    rho = float(torque_scale) if torque_scale else max(float(np.linalg.norm(arms, axis=1).max()), 1e-3)
    edges = friction_cone_edges(n, mu, n_edges)
    k, m = edges.shape[:2]
    tau = np.cross(np.broadcast_to(arms[:, None], edges.shape), edges) / rho
    return np.concatenate([edges, tau], axis=-1).reshape(k * m, 6).T, np.kron(np.eye(k), np.ones(m))


def lift_loads(tilt_deg: float) -> list[np.ndarray]:
    """The wrenches (6,) the contacts must supply, in weights: the weight vertical, then tilted by
    ``tilt_deg`` toward +-x and +-y (the accelerations of a lift); the vertical alone at 0."""
    s, c = np.sin(np.deg2rad(tilt_deg)), np.cos(np.deg2rad(tilt_deg))
    forces = [(0.0, 0.0, 1.0)] + ([(s, 0, c), (-s, 0, c), (0, s, c), (0, -s, c)] if tilt_deg > 0 else [])
    return [np.array([*f, 0.0, 0.0, 0.0]) for f in forces]


def _solve(wrench: np.ndarray, per_contact: np.ndarray, target: np.ndarray) -> float:
    k = per_contact.shape[0]
    A_eq = np.concatenate([wrench, np.zeros((6, 1))], axis=1)              # t has no part in the balance
    A_ub = np.concatenate([per_contact, -np.ones((k, 1))], axis=1)           # each normal force <= t
    cost = np.zeros(A_eq.shape[1])
    cost[-1] = 1.0
    res = linprog(cost, A_ub=A_ub, b_ub=np.zeros(k), A_eq=A_eq, b_eq=target, bounds=(0, None), method="highs")
    return float(res.x[-1]) if res.status == 0 else float("inf")


def required_grip(points, inward_normals, center, *, mu: float = 0.5, n_edges: int = 8,
                  tilt_deg: float = 15.0, torque_scale: float | None = None, stop_above: float | None = None
                  ) -> float:
    """The largest normal force (in object weights) that contacts ``points`` (k, 3) with inward
    unit normals (k, 3) must press to hold the weight about ``center`` (3,), worst over the vertical
    weight and the weight tilted by ``tilt_deg`` toward +-x and +-y; inf where they cannot. With
    ``stop_above``, the loads stop once one needs more than that: the value returned is then only
    known to exceed ``stop_above`` (a choice of the smallest grip needs no more)."""
    if len(np.asarray(points).reshape(-1, 3)) == 0:
        return float("inf")
    wrench, per_contact = contact_wrenches(points, inward_normals, center, mu=mu, n_edges=n_edges,
                                           torque_scale=torque_scale)
    worst = 0.0
    for load in lift_loads(tilt_deg):    # the contacts push the object up against its weight
        worst = max(worst, _solve(wrench, per_contact, load))
        if not np.isfinite(worst) or (stop_above is not None and worst > stop_above):
            break
    return worst


def unbalanced_weight(points, inward_normals, center, *, bound: float = 5.0, mu: float = 0.5, n_edges: int = 8,
                      tilt_deg: float = 15.0, torque_scale: float | None = None) -> float:
    """How much of the weight's wrench contacts ``points`` (k, 3) with inward unit normals (k, 3)
    leave unbalanced when every one presses at most ``bound`` weights: the least L1 residual of
    ``required_grip``'s balance (forces in weights, torques over the same torque scale), worst over
    the vertical and the four tilted weights. 0 where ``required_grip`` <= ``bound``; where no
    forces can hold the weight (inf grip) it still says how near the contacts come. No contact
    leaves the whole weight (its L1 norm: 1 vertical, cos + sin of ``tilt_deg`` tilted), and so
    does a contact that can only push sideways."""
    loads = lift_loads(tilt_deg)
    if len(np.asarray(points).reshape(-1, 3)) == 0:
        return max(float(np.abs(load).sum()) for load in loads)
    wrench, per_contact = contact_wrenches(points, inward_normals, center, mu=mu, n_edges=n_edges,
                                           torque_scale=torque_scale)
    k, km = per_contact.shape
    A_eq = np.concatenate([wrench, np.eye(6), -np.eye(6)], axis=1)               # G f + r+ - r- = w
    A_ub = np.concatenate([per_contact, np.zeros((k, 12))], axis=1)
    cost = np.concatenate([np.zeros(km), np.ones(12)])
    worst = 0.0
    for load in loads:      # always feasible (the residual can take the whole load): f = 0 is a solution
        res = linprog(cost, A_ub=A_ub, b_ub=np.full(k, float(bound)), A_eq=A_eq, b_eq=load, bounds=(0, None),
                      method="highs")
        worst = max(worst, float(res.fun) if res.status == 0 else float(np.abs(load).sum()))
    return worst
