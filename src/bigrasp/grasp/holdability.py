"""Can the targets alone carry the object with a human hand's forces? A diagnostic per trial.

A method chooses *where* the hands go (its target contacts); the optimiser and the lift test then
decide whether a grasp there lifts. ``target_hold_force`` is the normal force per contact
(newtons) that holding the object would need if *every* target point were a contact with a
friction cone there (``wrench_lp.required_grip``: the weight vertical and tilted 15 degrees four
ways, about the centre of mass). One hand on the end of a pan's handle, for instance, must resist
the pan's weight on a 15 cm lever through contacts a few centimetres apart. Where the force
exceeds the lift test's ``fingertip_force`` (8 N a digit, ``bigrasp.sim.lift.LiftConfig``) the
targets are *not holdable*: a grasp that touches the object only there cannot hold it with
fingertip-scale forces. A grasp can still lift such an object when its palm and fingers wrap
beyond the targets (measured on the validation split: 4 of 16 single-handed trials with targets
that are not holdable lifted, 3 of 8 with targets that are), so this is a statement about the
targets a method picks, not a bound on the lift.

Trial rows carry ``target_hold_N`` and ``target_holdable``; the run report gives per method the
share of holdable targets (``sim/holdable_rate_<method>``) and the lift rate among them
(``sim/success_rate_holdable_<method>``).
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from bigrasp.grasp.wrench_lp import required_grip

GRAVITY = 9.81


def target_grip(targets: list[np.ndarray], points: np.ndarray, normals: np.ndarray, center: np.ndarray, *,
                mu: float = 0.5, n_edges: int = 8, tilt_deg: float = 15.0, tree: cKDTree | None = None,
                stop_above: float | None = None) -> float:
    """The normal force per contact, in object weights, that holding the object needs when every
    point of every hand's ``targets`` ((k, 3) each, metres) is a contact, its inward normal that of
    the nearest of the object's samples ``points``/outward ``normals``; inf where no forces there
    can hold it (``wrench_lp.required_grip``; with ``stop_above``, a value above it is only a
    lower bound)."""
    pts = np.concatenate([np.asarray(t, float).reshape(-1, 3) for t in targets if t is not None] or [np.zeros((0, 3))])
    if len(pts) == 0:
        return float("inf")
    tree = tree or cKDTree(np.asarray(points, float))
    inward = -np.asarray(normals, float)[tree.query(pts)[1]]
    return float(required_grip(pts, inward, np.asarray(center, float), mu=mu, n_edges=n_edges, tilt_deg=tilt_deg,
                               stop_above=stop_above))


def target_hold_force(targets: list[np.ndarray], points: np.ndarray, normals: np.ndarray, center: np.ndarray,
                      mass: float, *, mu: float = 0.5, n_edges: int = 8, tilt_deg: float = 15.0,
                      tree: cKDTree | None = None) -> float:
    """The normal force (N) per contact that holding ``mass`` kg needs when every point of every
    hand's ``targets`` is a contact (``target_grip`` in newtons); inf where no forces there can hold it."""
    weights = target_grip(targets, points, normals, center, mu=mu, n_edges=n_edges, tilt_deg=tilt_deg, tree=tree)
    return float(weights * mass * GRAVITY)


def holdable(force_n: float, fingertip_force: float) -> bool:
    """Whether a per-contact force bound (``target_hold_force``) is within a digit's force."""
    return bool(np.isfinite(force_n) and force_n <= fingertip_force)


def holdability_metrics(rows: list[dict], name=str) -> dict[str, float]:
    """Per method (``name`` writes its key): ``sim/holdable_rate_<method>``, the share of trials
    whose targets are holdable (``target_holdable``), and ``sim/success_rate_holdable_<method>``,
    the lift rate over those trials alone (absent where none is holdable)."""
    out: dict[str, float] = {}
    for method in sorted({r["method"] for r in rows}):
        mine = [r for r in rows if r["method"] == method and r.get("target_holdable") is not None]
        if not mine:
            continue
        ok = [r for r in mine if bool(r["target_holdable"])]
        out[f"sim/holdable_rate_{name(method)}"] = len(ok) / len(mine)
        if ok:
            out[f"sim/success_rate_holdable_{name(method)}"] = float(np.mean([bool(r["success"]) for r in ok]))
    return out
