"""GraspIt!'s autograsp: each finger closes until it touches the object.

ContactGrasp starts from GraspIt! grasps, whose fingers were closed onto the object by the
planner's autograsp; the lift test (``bigrasp.sim.lift``) then closes each finger only
``close_depth`` (5 mm of fingertip travel) further, so a finger that the optimiser leaves a
centimetre off the surface never touches it in the simulator. ``close_fingers`` closes every
finger chain of a batch of poses along the straight line in joint space from its optimised angles
to its flexion limits, and stops each chain at the last point of that line where none of its
collision spheres is within ``clearance`` of the object (the exact mesh distance) or of the
table. The chains close independently, as GraspIt!'s do; a chain that already touches at its
optimised angles keeps them.

The search is a scan of ``scan`` points along the line (all chains and poses in one batched
forward-kinematics pass per point; a fingertip moves at most ~5 mm between points, less than a
capsule's diameter plus a 6 mm handle, so no part is passed through), then ``bisect`` halvings of
the interval where each chain first touches.

With ``curl_on``, a chain whose proximal or middle phalanx touches first does not stop there, as a
human finger (and a Barrett hand's breakaway) does not: the joints up to the touching phalanx keep
their angles and the joints beyond it close on, the same scan and bisection for them alone, until
a phalanx further out touches or they reach their limits (at most one round per flexion joint).
The fingers wrap round a handle or a body instead of standing off it on their first phalanx.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from bigrasp.grasp.hand_terms import HandGeometry, collision_segments, penetration_queries


@dataclass
class AutograspConfig:
    enabled: bool = True
    scan: int = 32              # points along each chain's closing line
    bisect: int = 4             # halvings of the first touching interval (resolution 1/(scan 2^bisect))
    clearance: float = 0.0005   # m left between a closed finger and the object (the simulator presses on)
    limit_margin: float = 0.05  # rad: fingers close to this short of their flexion limits
    curl_on: bool = False       # the joints beyond a touching phalanx close on (see the module's text)

    def validate(self) -> None:
        if self.scan < 2 or self.bisect < 0:
            raise ValueError(f"autograsp.scan must be >= 2 and autograsp.bisect >= 0, got {self.scan} and {self.bisect}")
        if not 0.0 <= self.clearance < 0.01 or not 0.0 <= self.limit_margin < 0.5:
            raise ValueError(f"autograsp.clearance must be in [0, 0.01) m and autograsp.limit_margin in [0, 0.5) "
                             f"rad, got {self.clearance} and {self.limit_margin}")


def joint_chains(geo: HandGeometry) -> list[str]:
    """The chain ("index", ..., "thumb") of every joint, from its name ``<side>_<chain>_<joint>``."""
    return [j.name.split("_")[1] for j in geo.hand.model.joints]


def _sphere_chains(geo: HandGeometry) -> list[str]:
    """The chain of every penetration query sphere (capsule samples, then palm spheres), in
    ``penetration_queries``' order."""
    caps = [c for c in geo.hand.cap_chain for _ in range(geo.samples)]
    return caps + ["palm"] * len(geo.hand.model.palm_spheres)


def _touching(geo: HandGeometry, pos: torch.Tensor, rot: torch.Tensor, q: torch.Tensor, distance, ground_z,
              clearance: float, masks: torch.Tensor, active: torch.Tensor | None = None) -> torch.Tensor:
    """(B, C) whether chain c of pose b has a collision sphere within ``clearance`` of the object
    (``distance.signed``) or the table; ``masks`` (C, Q), or (B, C, Q) per pose, selects each
    chain's spheres. With ``active`` (B, C) bool, only the spheres of the active chains are queried
    and the inactive entries are False: every sphere's distance is its own (the same with or without
    the others)."""
    frames = geo.hand.fk(pos, rot, q)
    query, radii = penetration_queries(geo, *collision_segments(geo, frames))
    B, Q = query.shape[:2]
    masks = masks.expand(B, *masks.shape[-2:])
    if active is None:
        wanted = masks.any(1)                                 # spheres of no chain (the palm's) never count
    else:
        wanted = (active[:, :, None] & masks).any(1)         # (B, Q): spheres of a chain still closing
    hit = torch.zeros(B, Q, dtype=torch.bool)
    if bool(wanted.any()):
        pts = query[wanted]                                                # (N, 3)
        r = radii.double()[None].expand(B, Q)[wanted]
        gap = torch.as_tensor(distance.signed(pts.double().numpy())) - r
        if ground_z is not None:
            gap = torch.minimum(gap, pts[:, 2].double() - ground_z - r)
        hit[wanted] = gap < clearance
    return (hit[:, None, :] & masks).any(-1)                               # (B, C)


def _tensor(a, dtype: torch.dtype) -> torch.Tensor:
    return (a.detach() if torch.is_tensor(a) else torch.as_tensor(np.asarray(a))).to(dtype)


def close_fingers(geo: HandGeometry, pos, rot, q, distance, ground_z: float | None = None,
                  cfg: AutograspConfig | None = None) -> np.ndarray:
    """Joints (B, J) of poses (``pos`` (B, 3), ``rot`` (B, 3, 3), ``q`` (B, J)) with every finger
    closed until it touches the object (``distance``: a ``mesh_distance.MeshDistance``) or the
    table at ``ground_z``; with ``cfg.curl_on`` the joints beyond a touching phalanx close on; see the
    module's text."""
    cfg = cfg or AutograspConfig()
    with torch.no_grad():
        dt = geo.hand.lower.dtype
        pos, rot, q0 = (_tensor(a, dt) for a in (pos, rot, q))
        j_chain = joint_chains(geo)
        chains = sorted(set(j_chain))
        flex = geo.flexion.bool()
        target = torch.where(flex, (geo.hand.upper - cfg.limit_margin).expand_as(q0), q0)
        target = torch.maximum(target, q0)              # never open a finger past its optimised angle
        sph = _sphere_chains(geo)
        masks = torch.tensor([[s == c for s in sph] for c in chains])       # (C, Q)
        jmask = torch.tensor([[jc == c for jc in j_chain] for c in chains], dtype=dt)  # (C, J)
        B, C = q0.shape[0], len(chains)
        moving = flex[None].expand(B, -1).clone()       # (B, J) joints that close in this round
        lo_q, hi_q, touched = _close_round(geo, pos, rot, q0, target, moving, distance, ground_z, cfg,
                                           masks.expand(B, C, -1), jmask)
        if not cfg.curl_on:
            return lo_q.double().numpy()
        links = _phalanges(geo, chains)
        cap_sph = _capsule_spheres(geo)
        for _ in range(max(len(v) for v in links.values()) - 1):
            moving, sphere_masks = _beyond_touching(geo, hi_q, pos, rot, distance, ground_z, cfg, touched, moving,
                                                    chains, links, cap_sph)
            if not bool(moving.any()):
                break
            lo_q, hi_q, touched = _close_round(geo, pos, rot, lo_q, target, moving, distance, ground_z, cfg,
                                               sphere_masks, jmask)
        return lo_q.double().numpy()


def _close_round(geo: HandGeometry, pos, rot, q0, target, moving, distance, ground_z, cfg: AutograspConfig,
                 masks: torch.Tensor, jmask: torch.Tensor):
    """One closing of the ``moving`` (B, J) joints from ``q0`` toward ``target`` along a straight
    line per chain, each chain stopping where one of its ``masks`` (B, C, Q) spheres first comes
    within the clearance. Returns the last clear joints, the first touching ones (both (B, J)) and
    (B, C) whether each chain touched (a chain with no moving joint never does)."""
    dt = q0.dtype
    step = (target - q0) * moving.to(dt)

    def pose_at(s: torch.Tensor) -> torch.Tensor:   # s (B, C) closing fraction per chain
        return q0 + (s.to(dt) @ jmask) * step

    B, C = q0.shape[0], jmask.shape[0]
    closing = (moving.to(dt) @ jmask.T) > 0                            # (B, C) chains with a joint to close
    grid = torch.linspace(0.0, 1.0, cfg.scan, dtype=torch.float64)
    first = torch.full((B, C), cfg.scan, dtype=torch.long)             # first grid index touching
    for k in range(cfg.scan):   # only the chains not yet touching are queried
        open_ = (first == cfg.scan) & closing
        if not bool(open_.any()):
            break
        hit = _touching(geo, pos, rot, pose_at(grid[k].expand(B, C)), distance, ground_z, cfg.clearance, masks, open_)
        first = torch.where(hit & open_, torch.full_like(first, k), first)
    # the last clear point lies in [lo, hi]: a chain touching at its start has lo = hi = 0 (it keeps
    # its joints), one that never touches lo = hi = 1 (it closes fully)
    lo = grid[(first - 1).clamp_min(0)].expand(B, C).clone()
    hi = grid[first.clamp_max(cfg.scan - 1)].expand(B, C).clone()
    # (lo = hi stays put whatever the test says: only the other chains are queried)
    between = lo < hi
    for _ in range(cfg.bisect if bool(between.any()) else 0):
        mid = 0.5 * (lo + hi)
        hit = _touching(geo, pos, rot, pose_at(mid), distance, ground_z, cfg.clearance, masks, between)
        lo, hi = torch.where(hit, lo, mid), torch.where(hit, mid, hi)
    return pose_at(lo), pose_at(hi), (first < cfg.scan) & closing


def _phalanges(geo: HandGeometry, chains: list[str]) -> dict[str, list[tuple[int, int]]]:
    """Per chain, its flexion joints from the palm out, each with the capsule of the phalanx it moves."""
    model = geo.hand.model
    cap_of = {c.link: i for i, c in enumerate(model.capsules)}
    flex = geo.flexion.bool().tolist()
    j_chain = joint_chains(geo)
    return {c: [(j, cap_of[jt.child]) for j, jt in enumerate(model.joints)
                if j_chain[j] == c and flex[j] and jt.child in cap_of] for c in chains}


def _capsule_spheres(geo: HandGeometry) -> torch.Tensor:
    """(K, Q) bool: each capsule's spheres among ``penetration_queries``' (capsule samples, then palm)."""
    model = geo.hand.model
    caps = [i for i, _ in enumerate(model.capsules) for _ in range(geo.samples)]
    out = torch.zeros(len(model.capsules), len(caps) + len(model.palm_spheres), dtype=torch.bool)
    out[torch.tensor(caps), torch.arange(len(caps))] = True
    return out


def _beyond_touching(geo: HandGeometry, q_hit, pos, rot, distance, ground_z, cfg: AutograspConfig,
                     touched: torch.Tensor, moving: torch.Tensor, chains: list[str], links, cap_sph: torch.Tensor):
    """For the next round of ``curl_on``: the joints (B, J) beyond the outermost phalanx that touches at
    ``q_hit`` in each touched chain (a chain whose fingertip touches, or that did not touch, stops),
    and (B, C, Q) the spheres of the phalanges those joints move (the ones the next round tests);
    ``cap_sph`` is ``_capsule_spheres``."""
    index = {c: i for i, c in enumerate(chains)}
    cap_chain = torch.tensor([index.get(c.chain, -1) for c in geo.hand.model.capsules])
    active = torch.where(cap_chain[None] >= 0, touched[:, cap_chain.clamp_min(0)], False)    # (B, K)
    on = _touching(geo, pos, rot, q_hit, distance, ground_z, cfg.clearance, cap_sph, active)   # (B, K)
    B = q_hit.shape[0]
    nxt = torch.zeros_like(moving)
    masks = torch.zeros(B, len(chains), cap_sph.shape[1], dtype=torch.bool)
    for c, chain in enumerate(chains):
        seq = links[chain]
        hit = on[:, [k for _, k in seq]]                                              # (B, n), palm out
        outer = torch.where(hit, torch.arange(len(seq)), -1).max(1).values          # outermost touching, -1 none
        for r, (j, k) in enumerate(seq):
            beyond = (outer >= 0) & (outer < r)        # this phalanx lies beyond the touching one: it closes on
            nxt[:, j] |= beyond & moving[:, j]
            masks[:, c] |= beyond[:, None] & cap_sph[k][None]
    return nxt, masks
