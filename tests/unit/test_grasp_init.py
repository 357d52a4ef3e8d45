"""Initial hand poses: the side approach along the region's normal and the family from above."""
from __future__ import annotations

import numpy as np

from bigrasp.grasp.hand_terms import rest_candidates
from bigrasp.grasp.init import initial_poses
from bigrasp.hands.model import build_hand, flexion_mask

# a patch on the +x face of a box: outward normal +x
POINTS = np.array([[0.05, y, z] for y in np.linspace(-0.02, 0.02, 5) for z in np.linspace(-0.02, 0.02, 5)])
NORMALS = np.tile([1.0, 0.0, 0.0], (len(POINTS), 1))


def _poses(top_fraction: float, count: int = 40):
    return initial_poses(build_hand("right"), POINTS[:6], POINTS, NORMALS, np.zeros(3), count,
                         np.random.default_rng(3), cone_deg=25.0, top_fraction=top_fraction)


def test_seeds_face_the_region_along_its_normal_by_default():
    _, rots, _ = _poses(0.0)
    palm_normal = rots[:, :, 2]                        # the palm faces -direction, direction within 25 deg of +x
    assert (palm_normal @ np.array([-1.0, 0.0, 0.0]) > np.cos(np.deg2rad(25.0)) - 1e-9).all()


def test_a_share_of_the_seeds_approaches_from_above():
    pos, rots, _ = _poses(0.25)
    palm_normal = rots[:, :, 2]
    down = palm_normal @ np.array([0.0, 0.0, -1.0]) > np.cos(np.deg2rad(25.0)) - 1e-9
    side = palm_normal @ np.array([-1.0, 0.0, 0.0]) > np.cos(np.deg2rad(25.0)) - 1e-9
    assert down[-10:].all() and not down[:-10].any()   # the last 10 of 40 face down, no others
    assert side[:-10].all()
    model = build_hand("right")
    c_local = rest_candidates(model, 0.3 * flexion_mask(model)).mean(axis=0)
    hand_centre = pos + rots @ c_local                 # the candidates' centre sits off the patch along dirs
    assert (hand_centre[-10:, 2] > POINTS[:6, 2].mean() + 0.005).all()
    assert (hand_centre[:-10, 0] > 0.05 + 0.005).all()


def test_no_top_share_leaves_the_seeds_exactly_as_before():
    a, b = _poses(0.0), initial_poses(build_hand("right"), POINTS[:6], POINTS, NORMALS, np.zeros(3), 40,
                                      np.random.default_rng(3), cone_deg=25.0)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
