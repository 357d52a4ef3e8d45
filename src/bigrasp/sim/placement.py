"""Seating a synthesised hand pose on the object's collision shape: the last step of grasp synthesis,
before the lift test, as GraspIt!'s "approach to contact" and guarded close.

The optimiser sees the object as surface samples; the simulator as a convex decomposition. A pose
that the samples call touching can sit millimetres inside the decomposition, and the lift test
(rightly) calls such a start infeasible rather than letting the solver shove the object away.
``seat_grasps`` moves each hand, kinematically and without stepping the simulation, to the nearest
pose the simulator's shapes accept:

1. every finger chain that overlaps an obstacle (the object, the ground, the other hand) by more
   than ``depth`` is opened, its flexion joints scaled toward 0 in tenths, until it is clear;
2. while the palm (or a finger that opening could not clear) still overlaps, the base backs off
   against its palm normal in ``step`` increments, up to ``max_back`` in all; while it overlaps
   the table, the step goes up instead;
3. each chain then closes again (a guarded close): all its flexion joints by ``close_step`` rad at a
   time, toward the joint limits less ``limit_margin``, until one of its links touches (the
   PyBullet distance, collision margin included, is <= 0); a step that would overlap by more than
   ``depth`` is not taken, and a chain that finds nothing within ``max_close`` rad goes back to
   where step 1 left it. With ``breakaway`` (the default), a touching link stops only the joints that move it,
   and the joints beyond it close on (GraspIt!'s breakaway: a finger curls round a bar).

A hand that cannot be cleared within ``max_back`` keeps the deepest-backed pose; the lift test then
reports it infeasible. The lift test itself never moves a hand.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pybullet as p
from scipy.spatial.transform import Rotation

from bigrasp.grasp.types import HandGrasp
from bigrasp.sim import scene


@dataclass
class SeatConfig:
    enabled: bool = True
    depth: float = 0.001          # m a seated link may overlap an obstacle (PyBullet distance, margin included)
    step: float = 0.0005          # m per back-off step of the base
    max_back: float = 0.03        # m the base may back off
    close_step: float = 0.02      # rad per guarded-close step
    max_close: float = 0.8        # rad a chain may close past where it was opened to
    limit_margin: float = 0.05    # rad the guarded close keeps from the limits
    breakaway: bool = True        # a touching link stops only the joints that move it (_close_breakaway)

    def validate(self) -> None:
        from bigrasp.configs import require_positive
        require_positive(self, "grasp.study.seat", ("step", "max_back", "close_step"))
        require_positive(self, "grasp.study.seat", ("depth", "max_close", "limit_margin"), allow_zero=True)


def palm_normal(quaternion) -> np.ndarray:
    """(3,) world direction of the hand base's local +z (the palm normal of ``bigrasp.hands``)."""
    return Rotation.from_quat(np.asarray(quaternion, float)).apply([0.0, 0.0, 1.0])


def min_distance(cid: int, body: int, others: list[int], reach: float, link: int | None = None) -> float:
    """Smallest signed distance between ``body`` (or one of its links) and any of ``others``
    (negative = overlap); ``reach`` if nothing is within ``reach``."""
    kw = {} if link is None else {"linkIndexA": link}
    d = [c[8] for o in others for c in p.getClosestPoints(body, o, reach, physicsClientId=cid, **kw)]
    return float(min(d)) if d else float(reach)


def _chains(cid: int, hand: scene.SimHand) -> list[tuple[list[int], list[int]]]:
    """(joint positions in ``hand.joints``, link indices) of each finger chain: a chain starts at a
    joint whose parent is the base; its links are those joints' child links."""
    parent = {j: p.getJointInfo(hand.body, j, physicsClientId=cid)[16] for j in hand.joints}
    chains: list[tuple[list[int], list[int]]] = []
    for k, j in enumerate(hand.joints):
        if parent[j] == -1:
            chains.append(([], []))
        if chains:
            chains[-1][0].append(k)
            chains[-1][1].append(j)
    return chains


def _flexion(cid: int, hand: scene.SimHand, idx: list[int]) -> list[int]:
    names = [p.getJointInfo(hand.body, hand.joints[k], physicsClientId=cid)[1].decode() for k in idx]
    flex = [k for k, n in zip(idx, names) if not n.endswith("_abd")]
    return flex or idx


def _chain_distance(cid, hand, links, others, reach) -> float:
    return min(min_distance(cid, hand.body, others, reach, link) for link in links)


def seat_hand(cid: int, hand: scene.SimHand, position: np.ndarray, q: np.ndarray, others: list[int],
              cfg: SeatConfig, ground: int | None = None) -> tuple[np.ndarray, np.ndarray, dict]:
    """Seat one loaded hand (see the module docstring); returns (base position, joints, info).
    With ``ground`` (one of ``others``, the table), a step of the back-off while the hand overlaps
    the table goes up instead of against the palm normal: a hand approaching from the side has a
    horizontal normal, and backing off along it never lifts it out of the table."""
    lo, hi = scene.joint_limits(cid, hand.body, hand.joints)
    q = np.clip(np.asarray(q, float).copy(), lo, hi)
    normal = palm_normal(hand.orientation)
    reach = cfg.depth + 0.01
    raw = _chains(cid, hand)
    chains = [(_flexion(cid, hand, idx), links) for idx, links in raw]
    # each flexion joint's place along its chain: it moves the links from that place on
    orders = [np.array([idx.index(k) for k in flex]) for (flex, _), (idx, _) in zip(chains, raw)]
    offset = np.zeros(3)

    def place(t: float) -> None:       # t: the length of the back-off so far (its path is ``offset``)
        scene.place_base(cid, hand.body, position + offset, hand.orientation)
        scene.set_hand_joints(cid, hand, q)

    def open_chain(flex, links) -> None:
        start = q[flex].copy()
        for s in np.linspace(0.9, 0.0, 10):
            if _chain_distance(cid, hand, links, others, reach) >= -cfg.depth:
                return
            q[flex] = start * s
            scene.set_hand_joints(cid, hand, q)

    back, opened = 0.0, 0
    place(back)
    while True:
        for flex, links in chains:
            before = q[flex].copy()
            open_chain(flex, links)
            opened += int(not np.allclose(before, q[flex]))
        if min_distance(cid, hand.body, others, reach) >= -cfg.depth or back >= cfg.max_back - 1e-12:
            break
        step = min(cfg.max_back, back + cfg.step) - back
        low = ground is not None and min_distance(cid, hand.body, [ground], reach) < -cfg.depth
        offset += step * (np.array([0.0, 0.0, 1.0]) if low else -normal)
        back += step
        place(back)
    closed = 0
    for (flex, links), order in zip(chains, orders):
        touched = (_close_breakaway if cfg.breakaway else _close_as_one)(cid, hand, q, flex, links, order, others,
                                                                        reach, hi, cfg)
        closed += int(touched)
        scene.set_hand_joints(cid, hand, q)
    final = position + offset
    depth = max(0.0, -min_distance(cid, hand.body, others, reach))
    return final, q, {"back_mm": 1000.0 * back, "chains_opened": opened, "chains_touching": closed,
                      "depth_mm": 1000.0 * depth}


def _close_as_one(cid, hand, q, flex, links, order, others, reach, hi, cfg: SeatConfig) -> bool:
    """The guarded close of one chain with all its flexion joints together (module docstring, 3),
    ``q`` changed in place; whether a link of the chain touches."""
    start = q[flex].copy()
    top = np.maximum(hi[flex] - cfg.limit_margin, start)
    touched = False
    for k in range(1, int(np.ceil(cfg.max_close / cfg.close_step)) + 1):
        trial = np.minimum(start + k * cfg.close_step, top)
        q[flex] = trial
        scene.set_hand_joints(cid, hand, q)
        d = _chain_distance(cid, hand, links, others, reach)
        if d < -cfg.depth:                       # one step too far: keep the previous one
            q[flex] = np.minimum(start + (k - 1) * cfg.close_step, top)
            touched = k > 1
            break
        if d <= 0.0:
            touched = True
            break
        if np.all(trial >= top):
            break
    if not touched:
        q[flex] = start
    return touched


def _close_breakaway(cid, hand, q, flex, links, order, others, reach, hi, cfg: SeatConfig) -> bool:
    """The guarded close of one chain with breakaway, as GraspIt!'s autograsp closes a finger: all
    its flexion joints step together; when a link touches (or the next step would overlap it by
    more than ``depth``), the joints that move it stop (those at or before it along the chain)
    and the joints beyond it go on closing, so a finger whose first phalanx meets a bar curls its
    others round it. A joint that never stops on a touch goes back to where it was when the last
    joint before it stopped (where nothing touches at all, the chain goes back to its start).
    ``q`` changed in place; whether the chain closed onto a touch (as ``_close_as_one``: a chain
    that never moved does not count)."""
    flex = np.asarray(flex)
    start = q[flex].copy()
    top = np.maximum(hi[flex] - cfg.limit_margin, start)
    closing = start < top
    stopped = np.zeros(len(flex), bool)      # stopped on a touch
    since = start.copy()                     # each joint's value when the last stop before it came
    for _ in range(int(np.ceil(cfg.max_close / cfg.close_step))):
        if not closing.any():
            break
        before = q[flex].copy()
        q[flex] = np.where(closing, np.minimum(before + cfg.close_step, top), before)
        scene.set_hand_joints(cid, hand, q)
        first = int(order[closing].min())                # the links from here on moved
        d = np.array([min_distance(cid, hand.body, others, reach, link) if m >= first else reach
                      for m, link in enumerate(links)])
        over, touch = d < -cfg.depth, d <= 0.0
        if over.any():                                   # one step too far: back, and stop what moved it in
            q[flex] = before
            scene.set_hand_joints(cid, hand, q)
        hit = over | touch
        if hit.any():
            stop = closing & (order <= int(np.flatnonzero(hit).max()))
            stopped |= stop
            closing &= ~stop
            since = np.where(closing, q[flex], since)
        closing &= q[flex] < top
    if not stopped.any():
        q[flex] = start
        return False
    q[flex] = np.where(stopped, q[flex], since)
    return bool(np.any(q[flex] != start))


def seat_grasps(mesh_path: str | Path, grasps: list[HandGrasp], hand_urdfs: dict, lift_cfg, *,
                mass: float | None = None, cfg: SeatConfig | None = None) -> tuple[list[HandGrasp], dict]:
    """The grasps seated on the collision shape that ``lift_cfg`` simulates (same decomposition,
    same ground shift), one hand after the other in ``grasps`` order, each seated against the
    object, the ground and the hands seated before it. Returns the seated grasps (mesh frame) and
    per-side info."""
    from bigrasp.sim.object_body import load_object, prepare_object
    cfg = cfg or SeatConfig()
    if not cfg.enabled:
        return list(grasps), {}
    asset = prepare_object(mesh_path, lift_cfg.object, mass=mass)
    shift = np.array([0.0, 0.0, -asset.z_min])
    out, info, placed = [], {}, []
    with scene.direct_client(lift_cfg.time_step, 1) as cid:
        plane = scene.add_ground(cid, lift_cfg.ground_friction)
        obj = load_object(cid, asset, lift_cfg.object, shift)
        for g in grasps:
            q = np.asarray(g.joints, float).reshape(-1)
            pos = np.asarray(g.position, float) + shift
            hand = scene.load_hand(cid, g.side, Path(hand_urdfs[g.side]), pos, g.quaternion, len(q),
                                   lift_cfg.hand_friction)
            final, q_new, info[g.side] = seat_hand(cid, hand, pos, q, [obj, plane] + placed, cfg, ground=plane)
            placed.append(hand.body)
            out.append(replace(g, position=final - shift, joints=q_new))
    return out, info


def _sim_contacts(cid: int, hand: scene.SimHand, obj: int, reach: float
                  ) -> tuple[np.ndarray, np.ndarray, list[str], np.ndarray]:
    """Points (k, 3) on the object within ``reach`` of the hand's links, the object's inward unit
    normals there (world frame), the hand link of each, from PyBullet's closest points, and how
    each is pressed by its finger's closing (``closing_push``)."""
    cps = p.getClosestPoints(hand.body, obj, reach, physicsClientId=cid)
    pts = np.array([c[6] for c in cps], float).reshape(-1, 3)
    nrm = -np.array([c[7] for c in cps], float).reshape(-1, 3)   # contactNormalOnB points from the object out
    links = [scene.link_name(cid, hand.body, c[3]) for c in cps]
    on_hand = np.array([c[5] for c in cps], float).reshape(-1, 3)
    return pts, nrm, links, closing_push(cid, hand, on_hand, nrm, [c[3] for c in cps])


def closing_push(cid: int, hand: scene.SimHand, points: np.ndarray, inward: np.ndarray, link_ids: list[int],
                 step: float = 0.01) -> np.ndarray:
    """(k,): for each hand point (world, on link ``link_ids[i]``), the cosine between the way it moves
    when its finger closes (every flexion joint of the chain by ``step`` rad, as the lift test's
    grip closes a finger) and the object's inward normal ``inward[i]`` there. Near 1 the grip
    presses the contact on; below 0 closing draws the link off the object, so the contact carries
    nothing once the grip closes. NaN on the base (the palm, held by the arm), 0 where the chain is
    at its limit. Kinematic: the joints are put back as they were."""
    out = np.full(len(points), np.nan)
    chain_of = {}
    for idx, chain_links in _chains(cid, hand):
        for link in chain_links:
            chain_of[link] = tuple(_flexion(cid, hand, idx))
    q = np.array([p.getJointState(hand.body, j, physicsClientId=cid)[0] for j in hand.joints])
    lo, hi = scene.joint_limits(cid, hand.body, hand.joints)
    frame = lambda link: p.getLinkState(hand.body, link, computeForwardKinematics=True,  # noqa: E731
                                        physicsClientId=cid)[4:6]
    for flex in sorted(set(chain_of.get(k) for k in link_ids if k >= 0 and k in chain_of)):
        rows = [i for i, k in enumerate(link_ids) if k >= 0 and chain_of.get(k) == flex]
        local = []
        for i in rows:
            inv = p.invertTransform(*frame(link_ids[i]))
            local.append(p.multiplyTransforms(*inv, points[i].tolist(), [0, 0, 0, 1])[0])
        closed = q.copy()
        closed[list(flex)] = np.clip(q[list(flex)] + step, lo[list(flex)], hi[list(flex)])
        scene.set_hand_joints(cid, hand, closed)
        for i, loc in zip(rows, local):
            v = np.asarray(p.multiplyTransforms(*frame(link_ids[i]), loc, [0, 0, 0, 1])[0]) - points[i]
            size = float(np.linalg.norm(v))
            out[i] = 0.0 if size < 1e-9 else float(v @ inward[i]) / size
        scene.set_hand_joints(cid, hand, q)
    return out


def thumb_opposed(grasp: HandGrasp, min_angle_deg: float = 120.0) -> bool | None:
    """Whether the hand's thumb opposes another part of it: a thumb contact and a contact of
    another link whose inward normals are at least ``min_angle_deg`` apart (the two press toward
    each other, a pinch or a wrap). None where the contacts' links are unknown."""
    if grasp.contact_links is None or grasp.contact_normals is None:
        return None
    links = np.asarray(grasp.contact_links, dtype=object)
    n = np.asarray(grasp.contact_normals, float).reshape(-1, 3)
    thumb = np.array(["thumb" in str(k) for k in links], bool)
    if not thumb.any() or thumb.all():
        return False
    cos = n[thumb] @ n[~thumb].T
    return bool((cos <= np.cos(np.deg2rad(min_angle_deg))).any())


def seat_candidates(mesh_path: str | Path, per_hand: list[list[HandGrasp]], hand_urdfs: dict, lift_cfg, *,
                    mass: float | None = None, cfg: SeatConfig | None = None, contact_reach: float = 0.002
                    ) -> list[list[HandGrasp]]:
    """Every hand's candidates seated alone on the collision shape that ``lift_cfg`` simulates (the
    object and the ground, ``seat_hand``), each with the simulator's view of it: its contacts (the
    object's points within ``contact_reach`` of the seated hand and their inward normals, mesh
    frame) and its deepest overlap with the object or the ground (``penetration``, m). The choice
    among pairings (``grasp.study.ranked_pairings``) then reads the geometry the lift test will
    simulate, not the optimiser's mesh: a candidate that cannot be seated outside the
    decomposition's hulls (which fill a handle's loop or a rim's undercut) no longer looks
    holdable. Kinematic only: nothing is stepped, no lift is tried."""
    from bigrasp.sim.object_body import load_object, prepare_object
    cfg = cfg or SeatConfig()
    asset = prepare_object(mesh_path, lift_cfg.object, mass=mass)
    shift = np.array([0.0, 0.0, -asset.z_min])
    out: list[list[HandGrasp]] = []
    with scene.direct_client(lift_cfg.time_step, 1) as cid:
        plane = scene.add_ground(cid, lift_cfg.ground_friction)
        obj = load_object(cid, asset, lift_cfg.object, shift)
        loaded: dict[str, scene.SimHand] = {}
        for cands in per_hand:
            seated = []
            for g in cands:
                q = np.asarray(g.joints, float).reshape(-1)
                pos = np.asarray(g.position, float) + shift
                if g.side not in loaded:
                    loaded[g.side] = scene.load_hand(cid, g.side, Path(hand_urdfs[g.side]), pos, g.quaternion,
                                                     len(q), lift_cfg.hand_friction)
                hand = replace(loaded[g.side], orientation=np.asarray(g.quaternion, float))
                scene.place_base(cid, hand.body, pos, hand.orientation)
                final, q_new, info = seat_hand(cid, hand, pos, q, [obj, plane], cfg, ground=plane)
                pts, nrm, links, push = _sim_contacts(cid, hand, obj, contact_reach)
                seated.append(replace(g, position=final - shift, joints=q_new, contact_points=pts - shift,
                                      contact_normals=nrm, contact_links=links, contact_push=push,
                                      penetration=info["depth_mm"] / 1000.0))
            out.append(seated)
            for h in loaded.values():        # out of the way of the next hand's candidates
                scene.place_base(cid, h.body, np.array([0.0, 0.0, 10.0]), h.orientation)
    return out
