"""The ContactGrasp-style optimiser on a box with target patches on two opposite faces."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch
import trimesh
from scipy.spatial.transform import Rotation

from bigrasp.errors import InputError
from bigrasp.grasp.geometry import segment_points
from bigrasp.grasp.optimise import optimise_bimanual, optimise_hand, optimise_hand_candidates
from bigrasp.grasp.problem import GraspOptConfig, object_surface
from bigrasp.hands.kinematics import TorchHand
from bigrasp.hands.model import build_hand, flexion_mask

HALF = np.array([0.06, 0.125, 0.06])
CFG = GraspOptConfig(n_init=32)


@pytest.fixture(scope="module")
def box():
    mesh = trimesh.creation.box(extents=2 * HALF)
    pts = object_surface(mesh, CFG).points
    patch = lambda y: pts[(np.abs(pts[:, 1] - y) < 1e-9) & (np.linalg.norm(pts[:, [0, 2]], axis=1) < 0.03)]  # noqa: E731
    return mesh, patch(-HALF[1]), patch(HALF[1])


def _box_sdf(p: np.ndarray) -> np.ndarray:
    q = np.abs(p) - HALF
    return np.linalg.norm(np.maximum(q, 0), axis=-1) + np.minimum(q.max(-1), 0)


def _posed(g):
    """World contact candidates and the exact deepest penetration of the hand into the box."""
    hand = TorchHand(build_hand(g.side), torch.float64)
    rot = Rotation.from_quat(g.quaternion).as_matrix()
    frames = hand.fk(torch.tensor(g.position)[None], torch.tensor(rot)[None], torch.tensor(g.joints)[None])
    cand = hand.candidates(frames)[0][0].numpy()
    p0, p1 = hand.capsules(frames)
    caps = segment_points(p0, p1, 12)[0].numpy()
    radii = np.repeat(hand.cap_radius.numpy(), 12)
    spheres = hand.palm_sphere_centers(frames)[0].numpy()
    depth = np.concatenate([radii - _box_sdf(caps), hand.palm_radius - _box_sdf(spheres)])
    return cand, max(depth.max(), 0.0)


def _check_grasp(g, targets):
    cand, depth = _posed(g)
    to_target = np.linalg.norm(targets[:, None] - cand[None], axis=-1).min(axis=1)
    assert depth < 0.005                       # exact box penetration below 5 mm
    assert np.median(to_target) < 0.015        # targets have hand candidates within ~1.5 cm
    assert to_target.mean() < 0.02
    assert len(g.contact_points) >= 2
    near = np.linalg.norm(g.contact_points[:, None] - targets[None], axis=-1).min(axis=1)
    assert near.max() < 0.015                  # what touches, touches the target region
    assert np.allclose(g.contact_normals[:, 1], -np.sign(targets[0, 1]), atol=1e-6)   # inward normals
    model = build_hand(g.side)
    assert np.all(g.joints >= model.lower - 1e-9) and np.all(g.joints <= model.upper + 1e-9)
    assert np.isclose(np.linalg.norm(g.quaternion), 1.0) and np.isfinite(g.energy)


def test_single_hand_on_a_box_face(box):
    mesh, _, right = box
    grasps, terms = optimise_hand_candidates("right", right, mesh, CFG)
    assert [g.energy for g in grasps] == sorted(g.energy for g in grasps)
    assert terms[0]["penetration"] < 1e-3 and terms[0]["joint_limits"] == 0.0
    _check_grasp(grasps[0], right)


def test_the_closing_phase_curls_the_fingers_onto_the_object_without_entering_it(box):
    mesh, _, right = box
    flex = flexion_mask(build_hand("right"))
    unclosed = optimise_hand("right", right, mesh, CFG)                     # close_steps=0, the default
    closed = optimise_hand("right", right, mesh, replace(CFG, close_steps=40))
    assert closed.joints[flex].mean() > unclosed.joints[flex].mean() + 0.2
    assert _posed(closed)[1] < 0.005                   # the penetration term stopped the curl


def test_bimanual_on_opposite_faces(box):
    mesh, left, right = box
    gl, gr, terms = optimise_bimanual(left, right, mesh, GraspOptConfig())   # default sizes
    assert (gl.side, gr.side) == ("left", "right")
    _check_grasp(gl, left)
    _check_grasp(gr, right)
    assert terms["inter_hand"] == 0.0 and terms["balance"] < 0.02
    assert terms["opposition"] < 0.1           # palms face each other across the box


def test_deterministic_and_bad_targets(box):
    mesh, _, right = box
    cfg = GraspOptConfig(n_init=8, steps=10)
    a, b = optimise_hand("right", right, mesh, cfg), optimise_hand("right", right, mesh, cfg)
    assert np.allclose(a.joints, b.joints) and a.energy == b.energy
    with pytest.raises(InputError):
        optimise_hand("right", np.zeros((3, 2)), mesh, cfg)


def test_both_hands_in_one_stacked_batch_give_the_terms_of_each_hand_alone(box):
    """The left hand runs as the right hand's geometry under a reflected base: every term, the
    candidates and the recovered link frames match the left hand's own FK."""
    from bigrasp.grasp import optimise as O
    from bigrasp.grasp.problem import hand_problem
    mesh, left_t, right_t = box
    cfg = GraspOptConfig(n_init=6)
    surf = object_surface(mesh, cfg)
    left, right = hand_problem("left", left_t, surf, cfg), hand_problem("right", right_t, surf, cfg)
    rng = np.random.default_rng(0)
    pl, pr = O._Pose(left, surf, cfg, rng), O._Pose(right, surf, cfg, rng)
    with torch.no_grad():                       # bent fingers, so the mirrored joint axes matter
        pl.q += 0.4 * torch.randn(pl.q.shape, generator=torch.Generator().manual_seed(1))
        pr.q += 0.4 * torch.randn(pr.q.shape, generator=torch.Generator().manual_seed(2))
        alone = O._terms(left, pl, cfg), O._terms(right, pr, cfg)
        stacked = O._both_terms(left, right, pl, pr, cfg)
    for a, s in zip(alone, stacked):
        for name in (*O._TERMS, "closing", "_cand", "_query", "_frames"):
            torch.testing.assert_close(s[name], a[name], atol=1e-6, rtol=1e-5, msg=name)
    assert (stacked[0]["_cand"] - stacked[1]["_cand"]).abs().max() > 0.05   # two different hands


def test_separate_synthesis_in_one_batch_equals_two_single_hand_runs(box):
    from bigrasp.grasp.optimise import optimise_hands_candidates
    mesh, left, right = box
    cfg = GraspOptConfig(n_init=8, steps=30, close_steps=5)
    (gl, tl), (gr, tr) = optimise_hands_candidates(left, right, mesh, cfg)
    for side, got, targets in (("left", gl, left), ("right", gr, right)):
        ref, _ = optimise_hand_candidates(side, targets, mesh, cfg)
        assert [g.side for g in got] == [side] * len(ref)
        for a, b in zip(got, ref):
            assert np.allclose(a.joints, b.joints, atol=1e-4) and np.allclose(a.position, b.position, atol=1e-5)
            assert a.energy == pytest.approx(b.energy, rel=1e-4, abs=1e-6)


def test_seeds_start_clear_of_the_objects_hull_and_the_table(box):
    """``init_clear_hull``: every seed's collision spheres start outside the box and above the
    table it stands on (the box's lowest face), however near the sampled pose put them."""
    from bigrasp.grasp.hand_terms import collision_segments, penetration_queries
    from bigrasp.grasp.optimise import _Pose
    from bigrasp.grasp.problem import hand_problem
    mesh, _, right = box
    cfg = replace(CFG, init_clear_hull=True, support_plane=True, init_distance=(0.0, 0.005))
    surface = object_surface(mesh, cfg)
    problem = hand_problem("right", right, surface, cfg)
    for clear in (False, True):
        pose = _Pose(problem, surface, replace(cfg, init_clear_hull=clear), np.random.default_rng(0))
        with torch.no_grad():
            q, r = penetration_queries(problem.geo, *collision_segments(problem.geo, pose.frames(problem)))
        depth = r.numpy()[None] - _box_sdf(q.double().numpy())
        ground = r.numpy()[None] - (q[..., 2].numpy() + HALF[2])
        inside = (np.maximum(depth, ground) > 1e-6).any(1)
        assert inside.all() if not clear else not inside.any()


def test_clearing_the_hull_equals_testing_every_seed_at_every_step(box):
    """``_clear_of_hull`` tests again only the seeds it moved: the positions equal those of the
    loop that tests every seed at every step."""
    from bigrasp.grasp.hand_terms import collision_segments, penetration_queries
    from bigrasp.grasp.init import initial_poses
    from bigrasp.grasp.optimise import _clear_of_hull
    from bigrasp.grasp.problem import hand_problem
    mesh, _, right = box
    cfg = replace(CFG, n_init=48, init_clear_hull=True, support_plane=True, init_distance=(0.0, 0.01))
    surface = object_surface(mesh, cfg)
    problem = hand_problem("right", right, surface, cfg)
    pos, rot, q = initial_poses(problem.geo.hand.model, problem.targets, surface.points, surface.normals,
                                surface.com, cfg.n_init, np.random.default_rng(1), cfg.init_flex, cfg.init_distance,
                                cfg.init_cone_deg, cfg.init_top_fraction)
    ref, hull, geo, back = pos.copy(), surface.hull_distance(), problem.geo, -rot[:, :, 2]
    with torch.no_grad():
        for _ in range(15):
            frames = geo.hand.fk(torch.tensor(ref, dtype=torch.float32), torch.tensor(rot, dtype=torch.float32),
                                 torch.tensor(q, dtype=torch.float32))
            qs, radii = penetration_queries(geo, *collision_segments(geo, frames))
            sd = hull.signed(qs.reshape(-1, 3).double().numpy()).reshape(qs.shape[:2])
            hit = (sd < radii.numpy()[None]).any(1)
            low = (qs[..., 2].numpy() - problem.obj.ground_z < radii.numpy()[None]).any(1)
            if not (hit | low).any():
                break
            ref[hit] += 0.01 * back[hit]
            ref[low, 2] += 0.01
    got = _clear_of_hull(problem, surface, pos, rot, q, cfg)
    assert not np.array_equal(ref, pos)          # some seeds were moved
    assert np.array_equal(got, ref)


def test_one_hands_families_in_one_pass_are_the_same_candidates_as_one_after_the_other(box):
    """``optimise_hand_families``: a wrap batch and a pinch family (other targets, seeds, weights,
    seed count, closing phase) optimised in one stacked pass give each family exactly the
    candidates of its own ``optimise_hand_candidates`` run; configs that cannot share a pass (other
    steps) run one by one, with the same result."""
    from bigrasp.grasp.optimise import families_stackable, optimise_hand_families
    from bigrasp.grasp.pinch import pinch_opt
    mesh, _, right = box
    wrap = GraspOptConfig(n_init=8, steps=20, close_steps=5, exact_distance=True, support_plane=True)
    pinch = pinch_opt(replace(wrap, n_init=6, steps=10), weight=5.0)
    faces = np.array([[0.0, -HALF[1], 0.0], [0.0, HALF[1], 0.0]])   # thumb on one face, fingers on the other
    assert families_stackable([wrap, pinch])
    assert not families_stackable([wrap, replace(pinch, steps=21)])
    assert not families_stackable([wrap, replace(pinch, langevin=replace(pinch.langevin, enabled=True))])
    for cfgs in ([wrap, pinch], [wrap, replace(pinch, steps=21)]):
        families = [(right, cfgs[0]), (faces, cfgs[1])]
        got = optimise_hand_families("right", families, mesh)
        assert [len(g) for g, _ in got] == [cfgs[0].top_k, cfgs[1].top_k]
        for (grasps, terms), (targets, cfg) in zip(got, families):
            ref, ref_terms = optimise_hand_candidates("right", targets, mesh, cfg)
            for a, b in zip(grasps, ref):
                np.testing.assert_allclose(a.position, b.position, atol=1e-7)
                np.testing.assert_allclose(a.joints, b.joints, atol=1e-7)
                assert a.energy == pytest.approx(b.energy, rel=1e-6, abs=1e-9)
                assert len(a.contact_points) == len(b.contact_points)
            assert [t["pinch"] for t in terms] == pytest.approx([t["pinch"] for t in ref_terms], rel=1e-6, abs=1e-9)
    # the families differ (else the test could not tell them apart)
    assert np.abs(got[0][0][0].position - got[1][0][0].position).max() > 0.01


def test_stacked_terms_refuse_blocks_that_do_not_cover_the_batch(box):
    from bigrasp.grasp.hand_terms import stacked_hand_terms
    from bigrasp.grasp.optimise import _Pose
    from bigrasp.grasp.problem import hand_problem
    mesh, left, right = box
    surface = object_surface(mesh, CFG)
    problem = hand_problem("right", right, surface, CFG)
    pose = _Pose(problem, surface, replace(CFG, n_init=4), np.random.default_rng(0))
    frames = pose.frames(problem)
    parts = [(problem.targets_t, problem.obj.non_contact)] * 2
    with pytest.raises(ValueError, match="blocks of"):
        stacked_hand_terms(problem.geo, frames, pose.q, parts, problem.obj, 1.0, 0.005, sizes=[1, 2])
    a, b = stacked_hand_terms(problem.geo, frames, pose.q, parts, problem.obj, 1.0, 0.005, sizes=[1, 3])
    assert a["penetration"].shape == (1,) and b["penetration"].shape == (3,)


def test_both_hands_with_their_pinch_families_in_one_pass_are_the_pairs_one_after_the_other(box):
    """``optimise_hands_with_pinch``: the two wrap batches and the two pinch families in one
    stacked pass give exactly ``optimise_hands_candidates`` on each pair; configs that cannot
    share a pass are refused."""
    from bigrasp.grasp.optimise import optimise_hands_candidates, optimise_hands_with_pinch
    from bigrasp.grasp.pinch import pinch_opt
    mesh, left, right = box
    wrap = GraspOptConfig(n_init=6, steps=16, close_steps=4, exact_distance=True, support_plane=True)
    pinch = pinch_opt(replace(wrap, n_init=4, steps=8), weight=5.0)
    faces_l = np.array([[-HALF[0], -0.05, 0.0], [HALF[0], -0.05, 0.0]])
    faces_r = np.array([[-HALF[0], 0.05, 0.0], [HALF[0], 0.05, 0.0]])
    got = optimise_hands_with_pinch(left, right, faces_l, faces_r, mesh, wrap, pinch)
    ref = [*optimise_hands_candidates(left, right, mesh, wrap), *optimise_hands_candidates(faces_l, faces_r, mesh, pinch)]
    assert [g[0][0].side for g in got] == ["left", "right", "left", "right"]
    for (grasps, _), (expect, _) in zip(got, ref):
        assert len(grasps) == len(expect)
        for a, b in zip(grasps, expect):
            np.testing.assert_allclose(a.position, b.position, atol=1e-7)
            np.testing.assert_allclose(a.joints, b.joints, atol=1e-7)
            assert a.energy == pytest.approx(b.energy, rel=1e-6, abs=1e-9)
    with pytest.raises(ValueError, match="cannot share"):
        optimise_hands_with_pinch(left, right, faces_l, faces_r, mesh, wrap, replace(pinch, steps=17))
