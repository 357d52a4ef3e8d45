"""The "disturbed annotation" of the paper's robustness study (Sec. 4.3, "Robustness to manual
annotation"): "we randomly scramble the user's bimanual contact point annotations on the object
surface ... The ratio of disturbed labeling to accurate labeling is 3:1."

What is done exactly (interpretation):
1. Users: n_disturbed = floor(n_users * ratio / (ratio + 1) + 0.5) users, drawn at random, are
   disturbed (30 users, ratio 3 -> 23 disturbed, 7 accurate; 40 users -> 30 and 10).
2. The disturbed users are dealt (in random order, round-robin) into G = round(ratio) groups,
   each the size of the accurate group. Each group gets one scrambled annotation: a right spot
   and a left spot drawn uniformly among the surface points. Each user of the group moves their
   right box to the right spot and their left box to the left spot: the box is refitted to the
   local surface there (surface patch, facing the spot's normal) and gets that user's own fresh
   centre / size / orientation jitter.
3. The vote threshold is scaled by the accurate share, threshold / (ratio + 1), so that each of
   the 1 + G groups (one accurate, G scrambled) yields its own consensus regions: users and
   votes are ratio : 1 disturbed : accurate, as in the paper (the labelled *area* ratio depends
   on the object: 1.2-4.9 on the toy objects, 0.4 on the toy tool whose accurate boxes already
   cover 60 % of it). A plain vote at the normal threshold would drop the accurate minority.
"""
from __future__ import annotations

import numpy as np

from bigrasp.annotation.boxes import OrientedBox, fit_hand_box


def disturbed_user_mask(n_users: int, ratio: float, rng: np.random.Generator) -> np.ndarray:
    """Random (n_users,) bool mask with floor(n_users * ratio / (ratio + 1) + 0.5) True."""
    n_disturbed = int(np.floor(n_users * ratio / (ratio + 1.0) + 0.5))
    mask = np.zeros(n_users, dtype=bool)
    mask[rng.permutation(n_users)[:n_disturbed]] = True
    return mask


def disturbed_vote_threshold(threshold: float, ratio: float) -> float:
    """The vote threshold scaled to one group's share of the users: threshold / (ratio + 1)."""
    return threshold / (ratio + 1.0)


def scramble_boxes(boxes, disturbed: np.ndarray, ctx, cfg, rng: np.random.Generator
                   ) -> list[tuple[OrientedBox, OrientedBox]]:
    """Move the disturbed users' boxes to their group's random surface spots (module docstring)."""
    users = rng.permutation(np.flatnonzero(disturbed))
    n_groups = max(1, int(round(cfg.disturbed_ratio)))
    spots = rng.integers(0, len(ctx.points), (n_groups, 2))  # (G, 2) right / left point ids
    everywhere = np.ones(len(ctx.points), dtype=bool)
    half = np.minimum(np.asarray(cfg.hand_half_size, float),
                      cfg.max_box_fraction * np.max(np.linalg.norm(ctx.points - ctx.center, axis=1)))
    jit = (cfg.box_jitter, cfg.size_jitter, cfg.angle_jitter_deg)
    out = list(boxes)
    for rank, user in enumerate(users):
        r_spot, l_spot = spots[rank % n_groups]
        out[user] = tuple(
            fit_hand_box(int(s), everywhere, ctx.points, ctx.normals, False, half, rng, *jit)
            for s in (r_spot, l_spot)
        )
    return out
