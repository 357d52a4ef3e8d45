"""Terms of the ContactGrasp-style grasp energy (Brahmbhatt et al. 2019, re-expressed in torch).

ContactGrasp "encourages the hand to approach the contact points and discourages it from touching
the other points" (paper Sec. 3.5). Every term returns a (B,) energy for B hand poses, in metres
(or radians for the joint limits), and is zero when its constraint holds.

Penetration-like terms use a squared hinge scaled by ``HINGE_SCALE``: relu(x)^2 / HINGE_SCALE. Its
gradient grows from zero at first touch, so a fingertip grazing the surface does not send Adam a
gradient spike that freezes the other coordinates (a plain hinge did exactly that), while at 1 cm
depth it equals the plain hinge.
"""
from __future__ import annotations

import torch

from bigrasp.grasp.geometry import segment_distance, signed_distance
from bigrasp.physics import balance_distance

HINGE_SCALE = 0.01  # metres


def squared_hinge(x: torch.Tensor) -> torch.Tensor:
    return torch.relu(x) ** 2 / HINGE_SCALE


def attraction_energy(cand: torch.Tensor, targets: torch.Tensor, pad_mask: torch.Tensor,
                      pad_weight: float = 1.0) -> torch.Tensor:
    """cand (B, M, 3), targets (K, 3) -> (B,).

    Interpretation of ContactGrasp's contact-map attraction for point targets: every target point
    pulls its nearest hand candidate (mean over targets of the distance), and every *pad* candidate
    (``pad_mask``, the fingertip pads) is pulled toward its nearest target with ``pad_weight`` so the
    fingers wrap onto the contact region instead of leaving one candidate to do all the work."""
    d = torch.cdist(targets.expand(cand.shape[0], -1, -1), cand)        # (B, K, M)
    to_hand = d.min(dim=2).values.mean(dim=1)
    to_target = d[:, :, pad_mask].min(dim=1).values.mean(dim=1)
    return to_hand + pad_weight * to_target


def palm_energy(cand: torch.Tensor, targets: torch.Tensor, palm_mask: torch.Tensor) -> torch.Tensor:
    """Mean distance of the palm candidates (B, M, 3)[:, palm_mask] to their nearest target, (B,).

    ContactGrasp's contact maps of power grasps include the palm; with the fingertip pads alone
    pulled to the targets the optimiser ends in fingertip touches with the palm a finger's length
    away, and closing the fingers then wraps nothing (our addition; weight 0, the library default,
    turns it off; the grasp study turns it on). Measured against pulling only the palm's centre
    (the mean of its candidates): 14 and 16 of 32 lifts (two seeds) against 11 and 8; on a flat
    patch smaller than the palm it leaves the hand hovering a finger's length off."""
    d = torch.cdist(cand[:, palm_mask], targets.expand(cand.shape[0], -1, -1))   # (B, P, K)
    return d.min(dim=2).values.mean(dim=1)


def closing_energy(q: torch.Tensor, lower: torch.Tensor, upper: torch.Tensor, flexion: torch.Tensor) -> torch.Tensor:
    """Mean over the flexion joints of (upper - q) / (upper - lower), in [0, 1] within limits, (B,).

    GraspIt!'s autograsp, as an energy: added in the optimiser's closing phase it curls every
    finger until the penetration term stops it on the object, so the optimised pose wraps what
    lies between palm and fingers instead of hovering at first touch."""
    span = (upper - lower).clamp_min(1e-6)
    return ((upper - q) / span)[:, flexion].mean(dim=1)


def repulsion_energy(cand_distance: torch.Tensor, cand_on_non_contact: torch.Tensor,
                     margin: float = 0.005) -> torch.Tensor:
    """Squared hinge on candidates closer than ``margin`` to the surface where their nearest surface
    sample is non-contact: cand_distance (B, M) signed distances, cand_on_non_contact (B, M) 0/1.

    ContactGrasp discourages hand contact outside the contact map; a candidate hovering over a
    target region, or touching it, costs nothing here."""
    return (cand_on_non_contact * squared_hinge(margin - cand_distance)).sum(dim=1)


def penetration_energy(query: torch.Tensor, radii: torch.Tensor, points: torch.Tensor, normals: torch.Tensor,
                       table: torch.Tensor, nearest: torch.Tensor | None = None) -> torch.Tensor:
    """Squared-hinge depth of hand collision spheres (centres (B, Q, 3), radii (Q,)) inside the
    object, summed (B,). Signed distance from sampled points + outward normals and their kNN
    ``table`` (see ``geometry.signed_distance``)."""
    return squared_hinge(radii - signed_distance(query, points, normals, table, nearest)).sum(dim=1)


def capsule_overlap_energy(a0: torch.Tensor, a1: torch.Tensor, ra: torch.Tensor, b0: torch.Tensor,
                           b1: torch.Tensor, rb: torch.Tensor) -> torch.Tensor:
    """Sum over paired capsules (B, P, 3 each; radii (P,)) of the squared hinge of ra + rb - distance, (B,).

    Spheres are capsules with p0 == p1. Used for self-penetration (pairs on different chains) and
    for the inter-hand term."""
    return squared_hinge(ra + rb - segment_distance(a0, a1, b0, b1)).sum(dim=1)


def joint_limit_energy(q: torch.Tensor, lower: torch.Tensor, upper: torch.Tensor) -> torch.Tensor:
    """sum relu(lower - q) + relu(q - upper) over joints, (B,); its gradient points back into range."""
    return (torch.relu(lower - q) + torch.relu(q - upper)).sum(dim=1)


def balance_energy(centroid_left: torch.Tensor, centroid_right: torch.Tensor, com: torch.Tensor) -> torch.Tensor:
    """Distance of the two hands' contact-centroid midpoint from the gravity line through the centre
    of mass (paper Eq. 7 applied to the hands' contacts), (B,)."""
    return balance_distance(centroid_left, centroid_right, center=com)


def opposition_energy(normal_left: torch.Tensor, normal_right: torch.Tensor) -> torch.Tensor:
    """(1 + n_l . n_r) / 2 in [0, 1] for the palm normals (B, 3): zero when the hands push against
    each other, so the combined wrench can cancel (squeeze) instead of pushing the object away."""
    return 0.5 * (1.0 + (normal_left * normal_right).sum(-1))


def pad_opposition_energy(pad_normals: torch.Tensor, thumb: torch.Tensor, fingers: torch.Tensor) -> torch.Tensor:
    """(1 + n_t . n_f) / 2 in [0, 1], (B,): n_t the thumb's distal-pad skin normal, n_f the unit mean
    of the finger distal-pad normals (``pad_normals`` (B, M, 3), ``thumb``/``fingers`` (M,) bool).
    Zero when the thumb pad faces the finger pads, i.e. the hand pinches the part between them
    (our addition to ContactGrasp, whose attraction alone lets all pads touch one side)."""
    n_t = pad_normals[:, thumb].mean(1)
    n_f = pad_normals[:, fingers].mean(1)
    n_f = n_f / n_f.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    n_t = n_t / n_t.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    return 0.5 * (1.0 + (n_t * n_f).sum(-1))


def pinch_energy(cand: torch.Tensor, targets: torch.Tensor, thumb: torch.Tensor,
                 fingers: torch.Tensor) -> torch.Tensor:
    """A two-sided pinch (B,): the thumb's distal pad (``thumb`` (M,) bool) to the first target and
    the opposing finger pads (``fingers``, the index and middle distal pads) to the mean of the
    others, the mean of both distances. With targets on the two faces of a thin part (``pinch``),
    the part ends between thumb and fingers, as a person picks a lying screwdriver up, which
    ContactGrasp's attraction (every pad to its nearest target) need not produce. (Our addition.)
    With one target (a hand given a single contact point) both sides aim at it: the mean of no
    other targets would be NaN, and a NaN term poisons every pose's gradient even where its
    weight is 0."""
    t = cand[:, thumb].mean(1)
    f = cand[:, fingers].mean(1)
    others = targets[1:] if len(targets) > 1 else targets
    return 0.5 * ((t - targets[0]).norm(dim=-1) + (f - others.mean(0)).norm(dim=-1))


def matched_centroid(cand: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """Mean of the candidate nearest to each target, (B, 3): where the hand's contacts are."""
    d = torch.cdist(targets.expand(cand.shape[0], -1, -1), cand)        # (B, K, M)
    idx = d.argmin(dim=2)                                                # (B, K)
    picked = torch.gather(cand, 1, idx[..., None].expand(-1, -1, 3))
    return picked.mean(dim=1)




def grasp_contacts(cand_sd: torch.Tensor, thumb: torch.Tensor, others: torch.Tensor, n_others: int = 3
                   ) -> torch.Tensor:
    """(B, 1 + n_others) candidate indices of a grasp's contacts: the thumb's distal pad (``thumb``
    (M,) bool, its first) and the ``n_others`` candidates of ``others`` (M,) nearest the surface
    (|d| of ``cand_sd`` (B, M)). A selection without gradient, re-made at every step: the grasp
    keeps whichever fingers, phalanges or palm points are closest to becoming its contacts
    (DexGraspNet draws its contact points at random and switches them during the search)."""
    t_idx = torch.nonzero(thumb)[0, 0]
    o_idx = torch.nonzero(others)[:, 0]
    with torch.no_grad():
        k = min(n_others, len(o_idx))
        pick = cand_sd[:, o_idx].abs().topk(k, dim=1, largest=False).indices
    return torch.cat([t_idx.expand(cand_sd.shape[0], 1), o_idx[pick]], dim=1)


def force_closure_energy(cand: torch.Tensor, cand_normals: torch.Tensor, contacts: torch.Tensor,
                         center: torch.Tensor, torque_scale: float) -> torch.Tensor:
    """DexGraspNet's relaxed force closure (Wang et al. 2023), || G n || / k (B,): the net wrench of
    unit inward forces at the grasp's k contacts (``contacts`` (B, k) indices into the candidates
    (B, M, 3)), each along -n, n the outward normal (B, M, 3) at its closest surface point, torques
    about ``center`` over ``torque_scale``. Zero when the contacts oppose (thumb against fingers or
    palm); about 1 when they all push one way. The contacts' distance is ``contact_energy``'s
    concern: together they make the grasp touch where its forces can balance."""
    gather = lambda t: torch.gather(t, 1, contacts[..., None].expand(-1, -1, 3))  # noqa: E731
    x, f = gather(cand), -gather(cand_normals)
    tau = torch.cross(x - center, f, dim=-1) / torque_scale
    wrench = torch.cat([f.sum(1), tau.sum(1)], dim=-1)                       # (B, 6)
    return torch.sqrt((wrench * wrench).sum(-1) + 1e-12) / contacts.shape[1]


def contact_energy(cand_sd: torch.Tensor, contacts: torch.Tensor) -> torch.Tensor:
    """Mean |d| (m) of the grasp's contacts (``contacts`` (B, k) indices into ``cand_sd`` (B, M)):
    DexGraspNet's E_dis, the contacts on the surface."""
    return torch.gather(cand_sd, 1, contacts).abs().mean(1)
