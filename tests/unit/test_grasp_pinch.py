"""Pinch grasps: the two opposite faces near a hand's targets, the pinch term, and the optimiser
bringing thumb and fingers to either side of a handle lying on the ground."""
from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh
from scipy.spatial.transform import Rotation

from bigrasp.grasp import energy as E
from bigrasp.grasp.hand_terms import hand_geometry
from bigrasp.grasp.pinch import PinchConfig, pinch_opt, pinch_points
from bigrasp.grasp.problem import GraspOptConfig
from bigrasp.hands.kinematics import TorchHand
from bigrasp.hands.model import build_hand

R = 0.014   # a screwdriver-sized handle: 2.8 cm thick, lying along x on z = 0


def _samples(mesh, n=3000):
    pts, faces = trimesh.sample.sample_surface(mesh, n, seed=0)
    return pts, mesh.face_normals[faces]


@pytest.fixture(scope="module")
def handle():
    mesh = trimesh.creation.cylinder(radius=R, height=0.12, sections=48)
    mesh.apply_transform(trimesh.geometry.align_vectors([0, 0, 1], [1, 0, 0]))
    mesh.apply_translation([0.0, 0.0, R])
    return mesh


def test_the_pinch_faces_of_a_lying_handle_are_its_two_sides_at_mid_height(handle):
    pts, nrm = _samples(handle)
    top = pts[(pts[:, 2] > 1.5 * R) & (np.abs(pts[:, 0]) < 0.02)]        # targets on the top
    pair = pinch_points(top, pts, nrm, PinchConfig(), center=np.array([0.0, 0.0, R]))
    assert pair is not None
    a, b = pair
    assert abs(a[1] + b[1]) < 0.004 and np.linalg.norm(a - b) == pytest.approx(2 * R, abs=0.003)
    assert abs(a[2] - R) < 0.004 and abs(b[2] - R) < 0.004                # a horizontal pinch axis
    assert np.abs(pair[:, 0]).max() < PinchConfig().radius                 # near the targets


def test_dense_samples_are_strided_to_bound_memory_and_find_the_same_faces(handle, monkeypatch):
    import bigrasp.grasp.pinch as pinch
    pts, nrm = _samples(handle, n=12000)                                    # ~4000 within the radius
    top = pts[(pts[:, 2] > 1.5 * R) & (np.abs(pts[:, 0]) < 0.02)]
    monkeypatch.setattr(pinch, "MAX_SAMPLES", 1000)
    shapes, einsum = [], np.einsum
    monkeypatch.setattr(pinch.np, "einsum", lambda spec, *ops: shapes.append(ops[0].shape) or einsum(spec, *ops))
    a, b = pinch_points(top, pts, nrm, PinchConfig(), center=np.array([0.0, 0.0, R]))
    assert shapes and all(s[:2] == (1000, 1000) for s in shapes)           # the pair arrays are bounded
    assert np.linalg.norm(a - b) == pytest.approx(2 * R, abs=0.003)
    assert abs(a[2] - R) < 0.004 and abs(b[2] - R) < 0.004


def test_no_pinch_on_a_plate_too_thin_to_reach_or_a_body_too_wide():
    plate = trimesh.creation.box(extents=[0.2, 0.02, 0.007])               # a wrench lying flat
    plate.apply_translation([0, 0, 0.0035])
    pts, nrm = _samples(plate)
    assert pinch_points(pts[np.abs(pts[:, 0]) < 0.01], pts, nrm, PinchConfig()) is None
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.08)
    ball.apply_translation([0, 0, 0.08])
    pts, nrm = _samples(ball)
    assert pinch_points(pts[pts[:, 0] > 0.07], pts, nrm, PinchConfig()) is None


def test_pinch_energy_is_zero_on_its_faces_and_pulls_thumb_and_fingers_apart():
    geo = hand_geometry(build_hand("right"), dtype=torch.float64)
    M = len(geo.thumb_pad)
    targets = torch.tensor([[0.0, -0.02, 0.0], [0.0, 0.02, 0.0]], dtype=torch.float64)
    cand = torch.zeros(1, M, 3, dtype=torch.float64)
    cand[0, geo.thumb_pad] = targets[0]
    cand[0, geo.pinch_pads] = targets[1]
    assert E.pinch_energy(cand, targets, geo.thumb_pad, geo.pinch_pads).item() == pytest.approx(0.0, abs=1e-12)
    cand = torch.zeros(1, M, 3, dtype=torch.float64, requires_grad=True)   # every pad in the middle
    e = E.pinch_energy(cand, targets, geo.thumb_pad, geo.pinch_pads)
    assert e.item() == pytest.approx(0.02)
    e.backward()
    assert cand.grad[0, geo.thumb_pad, 1].max() > 0 > cand.grad[0, geo.pinch_pads, 1].min()  # descent: thumb -y, fingers +y
    assert geo.pinch_pads.sum() == 2 and not (geo.pinch_pads & geo.thumb_pad).any()


def test_a_hand_given_one_target_point_is_optimised_without_nan():
    """A hand whose predicted contacts are a single point (BCPN's K-means can give one): the pinch
    term aims both sides at it instead of at the mean of no points (NaN, which reached every
    pose through the gradient and stopped the trial in the nearest-point search)."""
    from bigrasp.grasp.optimise import optimise_hand_candidates
    geo = hand_geometry(build_hand("right"), dtype=torch.float64)
    one = torch.tensor([[0.0, 0.02, 0.0]], dtype=torch.float64)
    cand = torch.zeros(1, len(geo.thumb_pad), 3, dtype=torch.float64)
    assert E.pinch_energy(cand, one, geo.thumb_pad, geo.pinch_pads).item() == pytest.approx(0.02)
    box = trimesh.creation.box(extents=(0.12, 0.24, 0.12))
    pts, _ = _samples(box, 800)
    grasps, _ = optimise_hand_candidates("right", pts[np.argmax(pts[:, 0])][None], box,
                                         GraspOptConfig(n_init=8, steps=20, top_k=2))
    assert len(grasps) == 2 and all(np.isfinite(g.energy) and np.isfinite(g.position).all() for g in grasps)


def test_the_pinch_optimiser_puts_thumb_and_fingers_on_either_side_above_the_ground(handle):
    from bigrasp.grasp.optimise import optimise_hand_candidates
    pts, nrm = _samples(handle, 1500)
    pair = pinch_points(pts[(pts[:, 2] > 1.5 * R) & (np.abs(pts[:, 0]) < 0.02)], pts, nrm, PinchConfig())
    cfg = pinch_opt(GraspOptConfig(n_init=32, steps=150))
    assert cfg.support_plane and cfg.weights.attraction == 0 and cfg.init_top_fraction == 1.0
    grasps, terms = optimise_hand_candidates("right", pair, (pts, nrm), cfg)
    g, t = grasps[0], terms[0]
    assert t["pinch"] < 0.012 and t["max_penetration_m"] < 0.003
    hand = TorchHand(build_hand("right"), torch.float64)
    frames = hand.fk(torch.tensor(g.position)[None], torch.tensor(Rotation.from_quat(g.quaternion).as_matrix())[None],
                     torch.tensor(g.joints)[None])
    cand = hand.candidates(frames)[0][0].numpy()
    geo = hand_geometry(build_hand("right"))
    thumb, fingers = cand[geo.thumb_pad.numpy()].mean(0), cand[geo.pinch_pads.numpy()].mean(0)
    assert np.sign(thumb[1] - 0.0) == np.sign(pair[0][1]) != np.sign(fingers[1])  # the handle between them
    p0, p1 = hand.capsules(frames)
    assert min(p0[0, :, 2].min(), p1[0, :, 2].min()) > 0.0                       # above the support plane


def test_the_pinch_family_weight_and_roll_reach_its_optimiser_and_a_bad_weight_is_refused():
    cfg = pinch_opt(GraspOptConfig(), weight=30.0, aligned_roll=False)
    assert cfg.weights.pinch == 30.0 and not cfg.init_pinch_roll
    assert pinch_opt(GraspOptConfig()).weights.pinch == 1.0 and not pinch_opt(GraspOptConfig()).init_pinch_roll
    assert pinch_opt(GraspOptConfig(), aligned_roll=True).init_pinch_roll
    with pytest.raises(ValueError, match="pinch.weight"):
        PinchConfig(weight=0.0).validate()


def test_a_heavier_pinch_term_brings_the_pads_onto_their_faces(handle):
    from bigrasp.grasp.optimise import optimise_hand_candidates
    pts, nrm = _samples(handle, 1500)
    pair = pinch_points(pts[(pts[:, 2] > 1.5 * R) & (np.abs(pts[:, 0]) < 0.02)], pts, nrm, PinchConfig())
    _, terms = optimise_hand_candidates("right", pair, handle, pinch_opt(GraspOptConfig(n_init=32, steps=150), 30.0))
    assert terms[0]["pinch"] < 0.002 and terms[0]["max_penetration_m"] < 0.003      # at weight 1: pinch 0.0098
