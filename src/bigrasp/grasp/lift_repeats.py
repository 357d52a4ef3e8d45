"""How much one lift's verdict can be trusted: the same grasp lifted again with hair's-breadth changes
(and the hands loaded in the other order), and in a second simulator.

``repeat_lifts`` moves every hand by at most ``max_shift`` (uniform in a ball) and turns it by at
most ``max_turn_deg`` (uniform angle about a uniform axis) about its palm's centre, and loads the
hands in the other order on every second repeat. A verdict is stable when the single lift agrees
with the repeats' majority (``agrees_with_majority``; a tie has no majority and counts as a
disagreement). ``cross_sim_lift`` re-runs the unperturbed lift in MuJoCo
(``bigrasp.sim.mujoco_lift``), a check of the test, not a replacement of it.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.spatial.transform import Rotation

from bigrasp.grasp.types import HandGrasp
from bigrasp.sim.lift import LiftConfig, LiftResult, lift_test


def _palm_centre(side: str) -> np.ndarray:
    from bigrasp.hands.model import build_hand
    return np.asarray(build_hand(side).palm_box_center, float) if side in ("right", "left") else np.zeros(3)


def perturbed(g: HandGrasp, rng: np.random.Generator, max_shift: float, max_turn_deg: float,
              centre: np.ndarray | None = None) -> HandGrasp:
    """``g`` moved by a uniform point of the ball of radius ``max_shift`` and turned by an angle
    uniform in [0, ``max_turn_deg``] about a uniform axis through its palm's centre."""
    d = rng.normal(size=3)
    shift = d / max(np.linalg.norm(d), 1e-12) * max_shift * rng.uniform() ** (1.0 / 3.0)
    axis = rng.normal(size=3)
    axis /= max(np.linalg.norm(axis), 1e-12)
    turn = Rotation.from_rotvec(axis * np.radians(rng.uniform(0.0, max_turn_deg)))
    rot = Rotation.from_quat(np.asarray(g.quaternion, float))
    pos = np.asarray(g.position, float)
    c = pos + rot.apply(_palm_centre(g.side) if centre is None else centre)
    return replace(g, position=c + turn.apply(pos - c) + shift, quaternion=(turn * rot).as_quat())


def repeat_lifts(mesh_path, grasps: list[HandGrasp], urdfs: dict, lift: LiftConfig, *, mass: float | None,
                 grips: dict | None, n: int, max_shift: float, max_turn_deg: float,
                 seed, seat=None) -> list[LiftResult]:
    """``n`` lift tests of ``grasps``, each with every hand perturbed (``perturbed``) by draws of
    ``seed``'s own, the odd ones with the hands loaded in the other order. With ``seat`` (grasps ->
    grasps, ``bigrasp.sim.placement.seat_grasps``), each perturbed pose is seated first, as the
    synthesis seats its own poses: the repeats then ask whether a pose a hair away *as the planner
    would give it* lifts too, not whether it starts inside the object."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        moved = [perturbed(g, rng, max_shift, max_turn_deg) for g in grasps]
        moved = seat(moved) if seat is not None else moved
        cfg = replace(lift, reverse_load_order=bool(i % 2) != lift.reverse_load_order, push_test=False)
        out.append(lift_test(mesh_path, moved, urdfs, cfg, mass=mass, grips=grips))
    return out


def agrees_with_majority(single: bool, repeats: list[bool]) -> bool:
    """Whether the single verdict is the repeats' majority (no majority in a tie: False)."""
    ok = sum(bool(r) for r in repeats)
    return (2 * ok > len(repeats)) == bool(single) and 2 * ok != len(repeats)


def repeat_fields(single: LiftResult, repeats: list[LiftResult]) -> dict:
    """The trial row's fields of the repeats: their success rate, the agreement and the outcomes."""
    ok = [r.success for r in repeats]
    return {"lift_rate": float(np.mean(ok)), "lift_repeats": len(repeats),
            "repeats_feasible": single.outcome != "infeasible" and all(r.outcome != "infeasible" for r in repeats),
            "lift_agrees": agrees_with_majority(single.success, ok),
            "repeat_outcomes": ",".join(r.outcome for r in repeats)}


def cross_sim_lift(mesh_path, grasps: list[HandGrasp], lift: LiftConfig, *, mass: float | None,
                   single: LiftResult) -> dict:
    """The same lift in MuJoCo: its outcome and whether it agrees with PyBullet's ``single``."""
    from bigrasp.sim.mujoco_lift import mujoco_lift_test
    from bigrasp.sim.object_body import prepare_object
    asset = prepare_object(mesh_path, lift.object, mass=mass)
    res = mujoco_lift_test(asset, grasps, lift, shift_z=-asset.z_min)
    return {"mujoco_outcome": res.outcome, "mujoco_success": bool(res.success),
            "mujoco_tilt_deg": float(res.tilt_deg), "mujoco_rise": float(res.rise),
            "sims_agree": bool(res.success) == bool(single.success),
            "both_feasible": single.outcome != "infeasible" and res.outcome != "infeasible"}
