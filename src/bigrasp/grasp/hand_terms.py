"""One hand's collision geometry for the optimiser and the per-hand energy terms evaluated on it.

The collision set is the hand's capsules followed by the palm spheres written as zero-length
capsules, so self-, object- and inter-hand penetration all use the same segment primitives.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from bigrasp.grasp import energy as E
from bigrasp.grasp.geometry import NearestSearch, gather_rows, segment_distance, segment_points, signed_distance
from bigrasp.hands.kinematics import TorchHand
from bigrasp.hands.model import HandModel, flexion_mask

# Palm spheres never collide with the first segment of a chain: they are attached at the MCP/CMC.
_ATTACHED = ("_proximal", "_metacarpal")
_PAIR_MARGIN = 1e-4  # m: a self-collision pair this much beyond reach of overlapping is left out (``self_penetration``)


@dataclass
class HandGeometry:
    hand: TorchHand
    pad_mask: torch.Tensor        # (M,) candidates pulled toward the targets (fingertip pads)
    thumb_pad: torch.Tensor       # (M,) the thumb's distal pad candidate(s)
    pinch_pads: torch.Tensor      # (M,) the index and middle distal pads, which oppose the thumb in a pinch
    palm_mask: torch.Tensor       # (M,) the palm's candidates
    flexion: torch.Tensor         # (J,) flexion joints (closing = increasing angle)
    radii: torch.Tensor           # (C + S,) collision radii
    pair_i: torch.Tensor          # (P,) self-collision pairs into the collision set
    pair_j: torch.Tensor
    samples: int                  # points per capsule for object penetration


def _self_pairs(model: HandModel) -> tuple[list[int], list[int]]:
    chains = [c.chain for c in model.capsules]
    links = [c.link for c in model.capsules]
    n_caps, n_sph = len(chains), len(model.palm_spheres)
    pi, pj = [], []
    for a in range(n_caps):
        for b in range(a + 1, n_caps):
            if chains[a] != chains[b]:
                pi.append(a), pj.append(b)
        if not links[a].endswith(_ATTACHED):
            for s in range(n_sph):
                pi.append(a), pj.append(n_caps + s)
    return pi, pj


def hand_geometry(model: HandModel, samples: int = 4, dtype: torch.dtype = torch.float32) -> HandGeometry:
    hand = TorchHand(model, dtype)
    pads = torch.tensor([c.name.endswith("distal_pad") for c in model.contact_candidates])
    thumb = torch.tensor([c.name.endswith("distal_pad") and "thumb" in c.name for c in model.contact_candidates])
    palm = torch.tensor([c.link.endswith("_palm") for c in model.contact_candidates])
    pinch = torch.tensor([c.name.endswith("distal_pad") and ("_index_" in c.name or "_middle_" in c.name)
                          for c in model.contact_candidates])
    radii = torch.cat([hand.cap_radius, torch.full((len(model.palm_spheres),), hand.palm_radius, dtype=dtype)])
    pi, pj = _self_pairs(model)
    return HandGeometry(hand, pads, thumb, pinch, palm, torch.as_tensor(flexion_mask(model)), radii, torch.tensor(pi),
                        torch.tensor(pj), samples)


def collision_segments(geo: HandGeometry, frames: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(B, C + S, 3) segment starts and ends of every collision primitive in the world."""
    p0, p1 = geo.hand.capsules(frames)
    spheres = geo.hand.palm_sphere_centers(frames)
    return torch.cat([p0, spheres], 1), torch.cat([p1, spheres], 1)


def penetration_queries(geo: HandGeometry, p0: torch.Tensor, p1: torch.Tensor):
    """Sphere centres (B, Q, 3) and radii (Q,) sampling the capsules (``samples`` each) and palm."""
    n_caps = geo.hand.cap_radius.shape[0]
    caps = segment_points(p0[:, :n_caps], p1[:, :n_caps], geo.samples)
    radii = torch.cat([geo.hand.cap_radius.repeat_interleave(geo.samples), geo.radii[n_caps:]])
    return torch.cat([caps, p0[:, n_caps:]], 1), radii


def self_penetration(geo: HandGeometry, p0: torch.Tensor, p1: torch.Tensor) -> torch.Tensor:
    """Squared-hinge capsule-capsule overlap over the pairs on different chains (B,)."""
    i, j = geo.pair_i, geo.pair_j
    if not torch.is_grad_enabled() or not (p0.requires_grad or p1.requires_grad):
        return E.capsule_overlap_energy(p0[:, i], p1[:, i], geo.radii[i], p0[:, j], p1[:, j], geo.radii[j])
    # With gradients, only the pairs that can overlap: two segments are at least as far apart as
    # their midpoints less their half-lengths, so a pair whose midpoints lie farther apart than
    # both radii and half-lengths (and a margin far above float rounding) has a zero hinge and a
    # zero gradient. The others' hinge arguments are put in their places of a zero (B, P): the
    # same values, element for element, the same sum and gradient, from fewer operations.
    r = geo.radii[i] + geo.radii[j]
    with torch.no_grad():
        mid, half = 0.5 * (p0 + p1), 0.5 * (p1 - p0).norm(dim=-1)             # (B, C + S, 3), (B, C + S)
        reach = r + half[:, i] + half[:, j] + _PAIR_MARGIN
        b, k = torch.nonzero((mid[:, i] - mid[:, j]).norm(dim=-1) < reach, as_tuple=True)
    x = p0.new_zeros(p0.shape[0], len(i))
    if len(b):
        ik, jk = i[k], j[k]
        x = x.index_put((b, k), r[k] - segment_distance(p0[b, ik], p1[b, ik], p0[b, jk], p1[b, jk]))
    return E.squared_hinge(x).sum(dim=1)



def inter_hand_penetration(qa: torch.Tensor, ra: torch.Tensor, qb: torch.Tensor, rb: torch.Tensor) -> torch.Tensor:
    """Overlap of hand a's collision spheres (B, Qa, 3), radii (Qa,) with hand b's, summed (B,).

    Uses the same sphere sampling as object penetration (one cdist instead of all capsule pairs)."""
    d = torch.cdist(qa, qb)                                                   # (B, Qa, Qb)
    return E.squared_hinge(ra[:, None] + rb[None, :] - d).sum(dim=(1, 2))


@dataclass
class SurfaceTensors:
    """The object for the energy: samples, outward normals, their kNN graph, the non-contact subset."""

    points: torch.Tensor        # (N, 3)
    normals: torch.Tensor       # (N, 3)
    table: torch.Tensor         # (N, k) kNN graph of the samples
    non_contact: torch.Tensor   # (N,) 1.0 where the sample is outside the contact region
    ground_z: float | None = None  # a support plane z = ground_z the hand must stay above; None = none
    exact: object = None           # a ``mesh_distance.MeshDistance`` of the object, or None (samples only)
    exact_band: float = 0.02       # m: queries nearer than this use ``exact``
    com: torch.Tensor | None = None    # (3,) centre of mass, for the force-closure torques
    torque_scale: float = 0.1      # m


def _exact_override(search: NearestSearch, key: str, query: torch.Tensor, sd: torch.Tensor,
                    normals: torch.Tensor, obj: SurfaceTensors) -> tuple[torch.Tensor, torch.Tensor]:
    """``sd`` (B, Q) and ``normals`` (B, Q, 3) of the sampled surface with the exact distance and
    normal of ``obj.exact`` where the query lies within ``obj.exact_band`` of the mesh."""
    if obj.exact is None:
        return sd, normals
    near, d, n = search.exact(key, query, obj.exact, obj.exact_band)
    if not bool(near.any()):
        return sd, normals
    idx = near.nonzero()[:, 0]
    flat = sd.reshape(-1).index_put((idx,), d)
    nflat = normals.reshape(-1, 3).index_put((idx,), n)
    return flat.reshape(sd.shape), nflat.reshape(normals.shape)


def hand_terms(geo: HandGeometry, frames: torch.Tensor, joints: torch.Tensor, targets: torch.Tensor,
               obj: SurfaceTensors, pad_weight: float, repulsion_margin: float,
               search: NearestSearch | None = None) -> dict[str, torch.Tensor]:
    """All single-hand terms (each (B,)) plus the candidates and primitives needed by bimanual terms.
    ``search`` (optional) speeds up the nearest-point queries across optimiser steps."""
    return stacked_hand_terms(geo, frames, joints, [(targets, obj.non_contact)], obj, pad_weight,
                              repulsion_margin, search, key=geo.hand.model.side)[0]


def stacked_hand_terms(geo: HandGeometry, frames: torch.Tensor, joints: torch.Tensor,
                       parts: list[tuple[torch.Tensor, torch.Tensor]], obj: SurfaceTensors,
                       pad_weight: float, repulsion_margin: float, search: NearestSearch | None = None,
                       key: str = "stacked", sizes: list[int] | None = None) -> list[dict[str, torch.Tensor]]:
    """``hand_terms`` for several hands of one geometry stacked in one batch: ``frames`` (P·B, L, 4, 4)
    holds P consecutive blocks of B poses, block p drawn to ``parts[p]`` = (targets (K_p, 3),
    non-contact mask (N,)) of the shared surface ``obj``. One pass over the stacked batch instead of
    P passes: the optimiser's cost is mostly per-operation overhead, so two hands cost about 1.4
    times one (a mirrored left hand is the right geometry under a reflected base, see
    ``optimise._both_terms``). ``sizes`` (optional) gives the blocks' lengths where they differ
    (one hand's candidate families, ``optimise.optimise_hand_families``). Returns one dict per
    part, as ``hand_terms``."""
    search = search or NearestSearch()
    cand, cand_n = geo.hand.candidates(frames)
    p0, p1 = collision_segments(geo, frames)
    query, qr = penetration_queries(geo, p0, p1)
    nearest = search(f"{key}/object", query, obj.points, obj.table)
    q_sd = signed_distance(query, obj.points, obj.normals, obj.table, nearest)
    q_sd, _ = _exact_override(search, f"{key}/object-exact", query, q_sd, gather_rows(obj.normals, nearest), obj)
    depth = torch.relu(qr - q_sd)                                                 # (B, Q)
    if obj.ground_z is not None:   # exact, where sampled ground cannot be: under the object's base
        depth = torch.maximum(depth, torch.relu(qr - (query[..., 2] - obj.ground_z)))
    cand_near = search(f"{key}/candidates", cand, obj.points, obj.table)          # (B, M)
    cand_sd = signed_distance(cand, obj.points, obj.normals, obj.table, cand_near)
    cand_sd, cand_nrm = _exact_override(search, f"{key}/candidates-exact", cand, cand_sd, gather_rows(obj.normals, cand_near),
                                         obj)
    com = obj.com if obj.com is not None else obj.points.mean(0)
    grasp_idx = E.grasp_contacts(cand_sd, geo.thumb_pad, ~geo.thumb_pad)
    shared = {
        "penetration": E.squared_hinge(depth).sum(dim=1),  # == E.penetration_energy
        "self_penetration": self_penetration(geo, p0, p1),
        "joint_limits": E.joint_limit_energy(joints, geo.hand.lower, geo.hand.upper),
        "pad_opposition": E.pad_opposition_energy(cand_n, geo.thumb_pad, geo.pad_mask & ~geo.thumb_pad),
        "closing": E.closing_energy(joints, geo.hand.lower, geo.hand.upper, geo.flexion),
        "force_closure": E.force_closure_energy(cand, cand_nrm, grasp_idx, com, obj.torque_scale),
        "contact": E.contact_energy(cand_sd, grasp_idx),
        "_max_penetration": depth.max(dim=1).values,
        "_cand": cand, "_query": query,
    }
    if sizes is None:
        sizes = [cand.shape[0] // len(parts)] * len(parts)
    if len(sizes) != len(parts) or sum(sizes) != cand.shape[0]:
        raise ValueError(f"stacked_hand_terms: blocks of {sizes} rows for {len(parts)} parts and {cand.shape[0]} poses")
    starts = np.cumsum([0, *sizes])
    out = []
    for p, (targets, non_contact) in enumerate(parts):
        s = slice(int(starts[p]), int(starts[p + 1]))
        terms = {name: v[s] for name, v in shared.items()}
        terms.update({
            "attraction": E.attraction_energy(cand[s], targets, geo.pad_mask, pad_weight),
            "repulsion": E.repulsion_energy(cand_sd[s], gather_rows(non_contact, cand_near[s]), repulsion_margin),
            "palm": E.palm_energy(cand[s], targets, geo.palm_mask),
            "pinch": E.pinch_energy(cand[s], targets, geo.thumb_pad, geo.pinch_pads),
            "_query_radii": qr,
        })
        out.append(terms)
    return out


def rest_candidates(model: HandModel, joints: np.ndarray) -> np.ndarray:
    """Candidate points (M, 3) in the palm frame for one joint vector (used to place initial poses)."""
    hand = TorchHand(model, torch.float64)
    with torch.no_grad():
        frames = hand.fk(torch.zeros(1, 3, dtype=torch.float64), torch.eye(3, dtype=torch.float64)[None],
                         torch.as_tensor(joints, dtype=torch.float64)[None])
        return hand.candidates(frames)[0][0].numpy()
