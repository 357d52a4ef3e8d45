"""The hands' contacts of the default method (``inference.contacts.method=patch``): physics-aware
refinement of the pair measured on the hand-sized sets around it, then those sets as the output.

1. The refinement (Sec. 3.4, :func:`bigrasp.refinement.refine_saliency`) runs with *patch sites*:
   the balance of a candidate pair is Eq. 7 of the centres of the two hands' sets
   (:class:`bigrasp.hand_patches.HandPatches`), not of its two points. It stops when that balance
   is below w_r. Human preference picks where the right hand goes: the refinement first keeps the
   right hand at its most salient point and moves only the left hand's
   (``inference.contacts.keep_right``); only when that cannot reach w_r do both move, as in the
   paper, and the prediction says so.
2. The output contacts are the two sets around the refined pair's anchors
   (:func:`bigrasp.hand_patches.patch_contacts`), so their balance is the refinement's.
3. When the refinement cannot reach w_r with the left hand on a point not labelled right-hand
   (a screwdriver whose handle BCPN labels right-handed everywhere: the left hand can only go on the
   shaft, off the balance line), the right hand keeps a point of its own label and the left hand
   goes where the two sets balance (:func:`bigrasp.hand_patches.balanced_left_anchor`), saying so.

The balance a user reads is then the balance of what a robot would touch.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from bigrasp.contacts import ContactConfig, Contacts
from bigrasp.hand_patches import LEFT, RIGHT, HandPatches, balanced_left_anchor, patch_contacts
from bigrasp.refinement import RefineConfig, RefineResult, hard_pair, patch_sites, refine_saliency

RIGHT_MOVED_NOTE = ("right hand moved from its most salient point for balance: no balanced set for the left "
                    "hand with the right one there")
OFF_SIDES_NOTE = ("left hand placed off BCPN's sides for balance: no balanced pair of hand-sized sets has its "
                  "left hand on a point not labelled right-hand")


@dataclass
class HandContacts:
    contacts: Contacts
    refine: RefineResult | None
    anchors: tuple[int, int]         # (right, left) point indices the two sets are grown from
    patches: HandPatches
    notes: list[str] = field(default_factory=list)

    def hand_sized(self) -> dict[str, bool]:
        return {"right": self.patches.hand_sized(self.anchors[0], RIGHT),
                "left": self.patches.hand_sized(self.anchors[1], LEFT)}

    def reach_m(self) -> dict[str, float]:
        return {"right": self.patches.reach(self.anchors[0], RIGHT),
                "left": self.patches.reach(self.anchors[1], LEFT)}


TIE_BREAK = 1e-3   # weight of the tie-break in the pair's ranking (B saturates at 1 on whole regions)


def hand_contacts(points, b, sides, scale: float, refine_cfg: RefineConfig, contact_cfg: ContactConfig,
                  *, refine: bool = True, right_hand=None, tie_break=None) -> HandContacts:
    """``points`` (N, 3) normalised, ``b`` (N,) the bimanual map, ``sides`` (N,) labels holding a
    right-hand point and a not-right one, ``scale`` metres per normalised unit. ``refine=False``
    (ablation baseline 7) grows the sets around the unrefined pair. ``right_hand`` (N,) bool: where
    the right hand may go when the left one is moved for balance (default ``sides == 1``; inference
    adds BCPN's own right-hand points when the sides are a fallback's). ``tie_break`` (N,) in [0, 1]
    ranks points of equal B (BSPN's map is 1 on hundreds of points of a mug, handle and body alike,
    and a plain argmax then takes the lowest index): the pair is ranked on B + 1e-3 · tie_break,
    inference passes BCPN's confidence in each point's side; the returned B_r is without it."""
    p = np.asarray(points, np.float32)
    sides = np.asarray(sides).reshape(-1).astype(np.int64)
    patches = HandPatches(p, sides, scale, core_radius_m=contact_cfg.core_radius_m,
                          reach_m=contact_cfg.reach_m, graph_k=contact_cfg.graph_k)
    notes: list[str] = []
    bump = np.zeros(len(p), np.float32) if tie_break is None else TIE_BREAK * np.asarray(tie_break, np.float32)
    ranked = np.asarray(b, np.float32) + bump
    sites = patch_sites(patches)
    anchors = hard_pair(torch.as_tensor(ranked), torch.as_tensor(sides == RIGHT))   # the unrefined pair
    ref = None
    if refine:
        ref = refine_saliency(p, ranked, sides, refine_cfg, sites,
                              right_anchor=anchors[0] if contact_cfg.keep_right else None)
        if contact_cfg.keep_right and not ref.reached:   # the left hand alone cannot balance it: both move
            both = refine_saliency(p, ranked, sides, refine_cfg, sites)
            both.iterations += ref.iterations
            if both.reached or both.balance_after < ref.balance_after:
                ref = both
                notes.append(RIGHT_MOVED_NOTE)
    if ref is not None:
        anchors = ref.pair_after
        if not ref.reached and contact_cfg.balance_off_sides:
            b_r = ref.b_refined
            right = np.flatnonzero(sides == RIGHT if right_hand is None else np.asarray(right_hand, bool))
            top = right[np.argsort(-b_r[right], kind="stable")[: refine_cfg.candidates]]
            moved = balanced_left_anchor(patches, b_r, top, refine_cfg.w_r)
            if moved is not None:
                anchors = moved
                notes.append(OFF_SIDES_NOTE)
        ref.b_refined = ref.b_refined - bump
    anchors = (int(anchors[0]), int(anchors[1]))
    out = HandContacts(patch_contacts(patches, *anchors), ref, anchors, patches, notes)
    for hand, sized in out.hand_sized().items():
        if not sized:
            notes.append(f"the {hand} hand's contact set spans only {out.reach_m()[hand] * 100:.1f} cm of the "
                         f"surface (a hand needs {contact_cfg.core_radius_m * 100:.0f} cm): the surface there is "
                         "too small for a hand")
    return out
