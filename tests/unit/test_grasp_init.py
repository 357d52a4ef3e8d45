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


def test_the_bar_axis_is_the_long_axis_of_a_bar_and_the_vertical_of_a_patch():
    from bigrasp.grasp.init import bar_axis
    bar = np.array([[0.05, y, z] for y in np.linspace(-0.04, 0.04, 17) for z in (-0.004, 0.0, 0.004)])
    assert abs(bar_axis(bar) @ np.array([0.0, 1.0, 0.0])) > 0.999
    assert np.allclose(bar_axis(POINTS), [0.0, 0.0, 1.0])            # a square patch: its spreads are equal


def test_bar_seeds_lay_the_palm_across_the_axis_facing_the_region():
    """The palm normal is perpendicular to the bar and faces it (against the region's normal, made
    perpendicular to the bar), the knuckle line runs along the bar: the fingers curl around it.
    Each within the 15 degree jitter; the frames are rotations."""
    from bigrasp.grasp.init import bar_rotations
    axis, n = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.3])
    rots, dirs = bar_rotations(n, axis, 200, np.random.default_rng(0))
    assert np.allclose(np.einsum("bij,bkj->bik", rots, rots), np.eye(3), atol=1e-9)
    assert np.allclose(np.linalg.det(rots), 1.0)
    palm, knuckles = rots[:, :, 2], rots[:, :, 1]
    assert np.abs(palm @ axis).max() < np.sin(np.deg2rad(15.0)) + 1e-9       # across the bar
    assert (palm @ np.array([-1.0, 0.0, 0.0]) > np.cos(np.deg2rad(15.0)) - 1e-9).all()   # facing it
    assert (np.abs(knuckles @ axis) > np.cos(np.deg2rad(15.0)) - 1e-9).all()             # along it
    assert ((knuckles @ axis) > 0).any() and ((knuckles @ axis) < 0).any()               # either way
    assert np.allclose(dirs, -palm)


def test_a_bar_share_of_the_seeds_is_laid_across_and_none_leaves_them_as_before():
    model = build_hand("right")
    bar = np.array([[0.05, y, 0.0] for y in np.linspace(-0.04, 0.04, 9)])
    normals = np.tile([1.0, 0.0, 0.0], (len(bar), 1))
    before = initial_poses(model, bar, bar, normals, np.zeros(3), 20, np.random.default_rng(3))
    none = initial_poses(model, bar, bar, normals, np.zeros(3), 20, np.random.default_rng(3), bar_fraction=0.0)
    half = initial_poses(model, bar, bar, normals, np.zeros(3), 20, np.random.default_rng(3), bar_fraction=0.5)
    assert all(np.array_equal(a, b) for a, b in zip(before, none))
    knuckles = half[1][:, :, 1]
    assert (np.abs(knuckles[:10, 1]) > np.cos(np.deg2rad(15.0)) - 1e-9).all()    # the first half along the bar (y)
    alone = initial_poses(model, bar, bar, normals, np.zeros(3), 10, np.random.default_rng(3))
    assert all(np.array_equal(a[10:], b) for a, b in zip(half, alone))           # the others as a batch of 10


def test_bar_slots_keep_the_best_bar_seeds_whatever_the_others_energies():
    import torch

    from bigrasp.grasp.optimise import candidate_order
    from bigrasp.grasp.problem import GraspOptConfig

    energy = torch.tensor([5.0, 6.0, 2.0, 3.0, 9.0, 4.0, 0.5, 7.0])               # seeds 0-1 lie across the bar
    plain = GraspOptConfig(top_k=4, init_bar_fraction=0.25)
    assert candidate_order(energy, plain) == [6, 2, 3, 5]                          # the 4 lowest energies
    assert candidate_order(energy, GraspOptConfig(top_k=4, init_bar_fraction=0.25, top_k_bar=1)) == [6, 2, 3, 0]
    both = GraspOptConfig(top_k=4, init_bar_fraction=0.25, top_k_bar=1, init_top_fraction=0.25, top_k_from_above=1)
    assert candidate_order(energy, both) == [6, 2, 3, 0]                            # seed 6 is from above too


def _pinch_pads(model, pos, rots, joints):
    import torch
    from bigrasp.grasp.init import pinch_pad_masks
    from bigrasp.hands.kinematics import TorchHand
    hand = TorchHand(model, torch.float64)
    cand = hand.candidates(hand.fk(torch.tensor(pos), torch.tensor(rots), torch.tensor(joints)))[0].numpy()
    thumb, fingers = pinch_pad_masks(model)
    return cand[:, thumb].mean(1), cand[:, fingers].mean(1)


def test_pinch_seeds_start_with_the_thumb_on_its_face_and_the_fingers_on_theirs():
    # the two faces of a bar 1.2 cm wide lying along x: the thumb's at y = -6 mm, the fingers' at +6 mm
    pair = np.array([[0.0, -0.006, 0.004], [0.0, 0.006, 0.004]])
    for side in ("right", "left"):
        model = build_hand(side)
        pos, rots, q = initial_poses(model, pair, POINTS, NORMALS, np.zeros(3), 64, np.random.default_rng(1),
                                     init_flex=0.1, top_fraction=1.0, pinch_roll=True)
        thumb, fingers = _pinch_pads(model, pos, rots, q)
        assert (thumb[:, 1] < -0.02).all() and (fingers[:, 1] > 0.02).all()       # straddling the bar
        span = fingers - thumb
        horiz = span[:, :2] / np.linalg.norm(span[:, :2], axis=1, keepdims=True)
        assert (horiz[:, 1] > np.cos(np.deg2rad(15.0 + 26.0))).all()              # the roll's jitter, the cone's tilt
        mid = 0.5 * (thumb + fingers)
        assert np.abs(mid[:, :2]).max() < 0.03      # over the bar: the cone (4 cm x sin 25 deg) and the joints jitter
        _, free_rots, _ = initial_poses(model, pair, POINTS, NORMALS, np.zeros(3), 64, np.random.default_rng(1),
                                        init_flex=0.1, top_fraction=1.0)
        t_free, f_free = _pinch_pads(model, pos, free_rots, q)
        assert ((f_free - t_free)[:, 1] < 0).sum() > 16       # a uniform roll puts the thumb across on many
