"""Sign and gradient of every grasp-energy term on hand-made cases."""
from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh

from bigrasp.grasp import energy as E
from bigrasp.grasp.geometry import neighbour_table, segment_distance, signed_distance
from bigrasp.grasp.hand_terms import (collision_segments, hand_geometry, inter_hand_penetration,
                                      penetration_queries, self_penetration)
from bigrasp.hands.model import build_hand


@pytest.fixture(scope="module")
def cube():
    """A 10 cm cube: 600 samples with outward normals, and its kNN table."""
    mesh = trimesh.creation.box(extents=[0.1, 0.1, 0.1])
    pts, faces = trimesh.sample.sample_surface(mesh, 600, seed=1)
    p = torch.tensor(pts, dtype=torch.float64)
    n = torch.tensor(mesh.face_normals[faces], dtype=torch.float64)
    return p, n, neighbour_table(pts)


def _q(*xyz):
    return torch.tensor([[list(xyz)]], dtype=torch.float64, requires_grad=True)


def test_signed_distance_on_a_cube(cube):
    p, n, table = cube
    assert signed_distance(_q(0.0, 0.0, 0.07), p, n, table).item() == pytest.approx(0.02, abs=1e-9)
    assert signed_distance(_q(0.0, 0.01, 0.03), p, n, table).item() == pytest.approx(-0.02, abs=1e-9)
    # just outside a convex edge: must never read as inside (single-nearest tangent planes did)
    for x in np.linspace(0.03, 0.049, 5):
        assert signed_distance(_q(x, 0.0, 0.055), p, n, table).item() > 0.0


def test_penetration_rises_inside_and_its_gradient_points_out(cube):
    p, n, table = cube
    r = torch.tensor([0.01], dtype=torch.float64)
    energies = []
    for z in (0.065, 0.055, 0.05, 0.04):
        q = _q(0.0, 0.0, z)
        e = E.penetration_energy(q, r, p, n, table)
        e.sum().backward()
        energies.append(e.item())
        if z < 0.06:
            assert q.grad[0, 0, 2] < 0 and abs(q.grad[0, 0, 0]) < 1e-9  # descent moves +z, outward
    assert energies[0] == 0.0 and energies[1] < energies[2] < energies[3]


def test_attraction_prefers_candidates_on_the_targets():
    targets = torch.tensor([[0.0, 0.0, 0.0], [0.02, 0.0, 0.0]], dtype=torch.float64)
    pads = torch.tensor([True, False])
    near = torch.tensor([[[0.001, 0.0, 0.0], [0.02, 0.0, 0.01]]], dtype=torch.float64, requires_grad=True)
    far = torch.tensor([[[0.0, 0.05, 0.0], [0.02, 0.05, 0.01]]], dtype=torch.float64)
    e_near = E.attraction_energy(near, targets, pads)
    assert e_near.item() < E.attraction_energy(far, targets, pads).item()
    e_near.sum().backward()
    assert near.grad[0, 1, 2] > 0      # descent pulls the second candidate down onto its target
    assert near.grad[0, 0, 0] > 0      # and the first back toward x = 0


def test_repulsion_pushes_candidates_off_non_contact_surface():
    sd = torch.tensor([[0.001, 0.001, 0.02]], dtype=torch.float64, requires_grad=True)
    on_nc = torch.tensor([[1.0, 0.0, 1.0]], dtype=torch.float64)    # the second sits on the target region
    e = E.repulsion_energy(sd, on_nc, margin=0.005)
    e.sum().backward()
    assert e.item() > 0 and sd.grad[0, 0] < 0                      # descent lifts it off the surface
    assert sd.grad[0, 1] == 0 and sd.grad[0, 2] == 0
    assert E.repulsion_energy(sd.detach()[:, 1:], on_nc[:, 1:], 0.005).item() == 0.0


def test_joint_limit_energy_and_gradient_back_into_range():
    lo, hi = torch.tensor([0.0, -1.0], dtype=torch.float64), torch.tensor([1.0, 1.0], dtype=torch.float64)
    q = torch.tensor([[1.2, -1.5]], dtype=torch.float64, requires_grad=True)
    e = E.joint_limit_energy(q, lo, hi)
    e.sum().backward()
    assert e.item() == pytest.approx(0.7)
    assert q.grad[0, 0] > 0 and q.grad[0, 1] < 0
    assert E.joint_limit_energy(torch.tensor([[0.5, 0.0]], dtype=torch.float64), lo, hi).item() == 0.0


def test_segment_distance_known_answers():
    t = lambda *v: torch.tensor(v, dtype=torch.float64)  # noqa: E731
    assert segment_distance(t(0, 0, 0), t(1, 0, 0), t(0, 1, 0), t(1, 1, 0)).item() == pytest.approx(1.0)
    assert segment_distance(t(0, 0, 0), t(1, 0, 0), t(0.5, -1, 0.3), t(0.5, 1, 0.3)).item() == pytest.approx(0.3)
    assert segment_distance(t(0, 0, 0), t(1, 0, 0), t(2, 0, 0), t(3, 0, 0)).item() == pytest.approx(1.0)
    assert segment_distance(t(0, 0, 0), t(0, 0, 0), t(1, 1, 0), t(1, -1, 0)).item() == pytest.approx(1.0)


def test_capsule_overlap_sign_and_gradient():
    a0 = torch.tensor([[[0.0, 0.0, 0.0]]], dtype=torch.float64)
    a1 = torch.tensor([[[0.05, 0.0, 0.0]]], dtype=torch.float64)
    b = torch.tensor([[[0.02, -0.03, 0.015]]], dtype=torch.float64, requires_grad=True)
    r = torch.tensor([0.01], dtype=torch.float64)
    e = E.capsule_overlap_energy(a0, a1, r, b, b + torch.tensor([0.0, 0.06, 0.0], dtype=torch.float64), r)
    e.sum().backward()
    assert e.item() > 0 and b.grad[0, 0, 2] < 0   # descent separates them along +z
    far = E.capsule_overlap_energy(a0, a1, r, b.detach() + 0.1, b.detach() + 0.15, r)
    assert far.item() == 0.0


def _frames(side, q, pos=(0.0, 0.0, 0.0)):
    geo = hand_geometry(build_hand(side), dtype=torch.float64)
    frames = geo.hand.fk(torch.tensor([pos], dtype=torch.float64), torch.eye(3, dtype=torch.float64)[None],
                         torch.tensor(np.asarray(q)[None], dtype=torch.float64))
    return geo, frames


def test_self_penetration_zero_at_rest_positive_when_fingers_cross():
    geo, frames = _frames("right", np.zeros(20))
    assert self_penetration(geo, *collision_segments(geo, frames)).item() == 0.0
    q = np.zeros(20)
    names = geo.hand.model.joint_names
    q[names.index("right_index_mcp_abd")], q[names.index("right_middle_mcp_abd")] = -0.35, 0.35
    geo, frames = _frames("right", q)
    assert self_penetration(geo, *collision_segments(geo, frames)).item() > 0.0


def test_inter_hand_penetration():
    gr, fr = _frames("right", np.zeros(20))
    qr, rr = penetration_queries(gr, *collision_segments(gr, fr))
    for offset, positive in ((0.0, True), (0.5, False)):
        gl, fl = _frames("left", np.zeros(20), pos=(0.0, 0.0, offset))
        ql, rl = penetration_queries(gl, *collision_segments(gl, fl))
        e = inter_hand_penetration(qr, rr, ql, rl).item()
        assert (e > 0) == positive


def test_balance_and_opposition_terms():
    com = torch.zeros(3, dtype=torch.float64)
    left = torch.tensor([[-0.1, 0.02, 0.0]], dtype=torch.float64)
    right = torch.tensor([[0.1, 0.02, 0.3]], dtype=torch.float64)
    assert E.balance_energy(left, right, com).item() == pytest.approx(0.02, abs=1e-6)
    nl = torch.tensor([[1.0, 0.0, 0.0]], dtype=torch.float64)
    assert E.opposition_energy(nl, -nl).item() == pytest.approx(0.0)
    assert E.opposition_energy(nl, nl).item() == pytest.approx(1.0)


def test_non_contact_mask():
    from bigrasp.grasp.problem import non_contact_mask
    pts = np.array([[0.0, 0, 0], [0.01, 0, 0], [0.05, 0, 0], [0.2, 0, 0]])
    targets = np.array([[0.0, 0, 0]])
    assert non_contact_mask(pts, targets, 0.02).tolist() == [False, False, True, True]
    explicit = non_contact_mask(pts, targets, 0.02, non_contact=np.array([[0.2, 0, 0]]))
    assert explicit.tolist() == [False, False, False, True]


def test_palm_energy_is_the_mean_palm_distance_and_pulls_the_palm_in():
    targets = torch.tensor([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]], dtype=torch.float64)
    palm = torch.tensor([True, True, False])
    cand = torch.tensor([[[0.0, 0.0, 0.03], [0.1, 0.04, 0.0], [5.0, 5.0, 5.0]]], dtype=torch.float64,
                        requires_grad=True)
    e = E.palm_energy(cand, targets, palm)
    assert e.item() == pytest.approx((0.03 + 0.04) / 2)          # the non-palm candidate is ignored
    e.sum().backward()
    assert cand.grad[0, 0, 2] > 0 and cand.grad[0, 1, 1] > 0     # descent moves each onto its target
    assert torch.all(cand.grad[0, 2] == 0)


def test_closing_energy_falls_as_flexion_joints_close_and_ignores_the_others():
    lower, upper = torch.tensor([-0.5, 0.0, 0.0]), torch.tensor([0.5, 2.0, 1.0])
    flex = torch.tensor([False, True, True])
    q = torch.tensor([[0.3, 0.0, 0.0], [0.3, 1.0, 0.5], [-0.3, 2.0, 1.0]], requires_grad=True)
    e = E.closing_energy(q, lower, upper, flex)
    assert e.tolist() == pytest.approx([1.0, 0.5, 0.0])          # open, half closed, closed
    e.sum().backward()
    assert torch.all(q.grad[:, 0] == 0) and torch.all(q.grad[:, 1:] < 0)   # descent closes the fingers


def test_support_plane_counts_a_hand_below_the_ground_as_penetration():
    """A hand beside a flat plate on z = 0, its lowest collision sphere 1 cm through the ground: the
    sampled plate alone reads it as outside (no ground under the hand); with the support plane the
    penetration is exactly that sphere's depth, and descent lifts the hand."""
    from bigrasp.grasp.hand_terms import SurfaceTensors, hand_terms
    plate = trimesh.creation.box(extents=[0.2, 0.04, 0.006])
    plate.apply_translation([0.0, 0.0, 0.003])
    pts, faces = trimesh.sample.sample_surface(plate, 400, seed=0)
    f64 = lambda a: torch.tensor(np.asarray(a), dtype=torch.float64)  # noqa: E731
    geo = hand_geometry(build_hand("right"), dtype=torch.float64)
    q = torch.zeros(1, 20, dtype=torch.float64)
    rot = torch.eye(3, dtype=torch.float64)[None]
    probe = geo.hand.fk(torch.zeros(1, 3, dtype=torch.float64), rot, q)
    query, radii = penetration_queries(geo, *collision_segments(geo, probe))
    bottom = float((query[0, :, 2] - radii).min())
    targets = f64([[0.0, 0.0, 0.006]])
    for ground, height, expect in ((None, -0.01, 0.0), (0.0, -0.01, 0.01), (0.0, 0.002, 0.0)):
        pos = torch.tensor([[0.0, 0.3, height - bottom]], dtype=torch.float64, requires_grad=True)
        obj = SurfaceTensors(f64(pts), f64(plate.face_normals[faces]), neighbour_table(pts),
                             torch.ones(len(pts), dtype=torch.float64), ground)
        terms = hand_terms(geo, geo.hand.fk(pos, rot, q), q, targets, obj, 1.0, 0.005)
        assert terms["_max_penetration"].item() == pytest.approx(expect, abs=1e-9)
        if expect:
            terms["penetration"].sum().backward()
            assert pos.grad[0, 2] < 0 and abs(pos.grad[0, 0]) < 1e-9   # descent moves the hand up


def test_force_closure_is_zero_for_opposed_contacts_and_one_for_contacts_pushing_one_way():
    """DexGraspNet's || G n || / k: a thumb opposite two fingers balances; four pads on one face do not."""
    from bigrasp.grasp.energy import force_closure_energy
    x = torch.tensor([[[0.03, 0, 0], [-0.03, 0.01, 0], [-0.03, -0.01, 0], [-0.03, 0, 0]]])
    n_opp = torch.tensor([[[1.0, 0, 0], [-1.0, 0, 0], [-1.0, 0, 0], [-1.0, 0, 0]]])   # outward normals
    n_one = torch.tensor([[[1.0, 0, 0]] * 4])
    opp = force_closure_energy(x, n_opp, torch.tensor([[0, 1, 2, 3]]), torch.zeros(3), 0.05)
    # thumb (x = +0.03) against fingers at -0.03: two against one does not balance; one against one does
    pair = force_closure_energy(x, n_opp, torch.tensor([[0, 3]]), torch.zeros(3), 0.05)
    one = force_closure_energy(x, n_one, torch.tensor([[0, 1, 2, 3]]), torch.zeros(3), 0.05)
    assert float(pair) < 1e-5 and float(one) > 0.99 and 0.0 < float(opp) < float(one)


def test_grasp_contacts_are_the_thumb_and_the_nearest_others():
    from bigrasp.grasp.energy import contact_energy, grasp_contacts
    sd = torch.tensor([[0.05, 0.001, 0.02, -0.002, 0.03]])
    thumb = torch.tensor([True, False, False, False, False])
    idx = grasp_contacts(sd, thumb, ~thumb, n_others=2)
    assert idx.tolist() == [[0, 1, 3]]
    assert float(contact_energy(sd, idx)) == pytest.approx((0.05 + 0.001 + 0.002) / 3)


def test_self_penetration_with_gradients_equals_every_pair_summed():
    """With gradients, ``self_penetration`` evaluates only the pairs within reach of overlapping;
    value and gradient are the very same as the hinge summed over every pair, on random hands
    (fingers crossed into each other and spread apart)."""
    for dtype in (torch.float32, torch.float64):
        geo = hand_geometry(build_hand("right"), dtype=dtype)
        rng = np.random.default_rng(5)
        lo, hi = geo.hand.lower.numpy(), geo.hand.upper.numpy()
        B, J = 64, len(lo)
        q = torch.tensor(rng.uniform(lo - 0.3, hi + 0.3, (B, J)), dtype=dtype, requires_grad=True)
        pos = torch.tensor(rng.normal(0, 0.1, (B, 3)), dtype=dtype, requires_grad=True)
        rot = torch.linalg.qr(torch.tensor(rng.normal(size=(B, 3, 3)), dtype=dtype))[0]
        grads, values = [], []
        for every in (False, True):
            frames = geo.hand.fk(pos, rot, q)
            p0, p1 = collision_segments(geo, frames)
            if every:
                i, j = geo.pair_i, geo.pair_j
                e = E.capsule_overlap_energy(p0[:, i], p1[:, i], geo.radii[i], p0[:, j], p1[:, j], geo.radii[j])
            else:
                e = self_penetration(geo, p0, p1)
            values.append(e.detach().clone())
            grads.append(torch.autograd.grad(e.sum(), [q, pos]))
        assert (values[0] > 0).sum() > 10 and (values[0] == 0).sum() > 0
        assert torch.equal(values[0], values[1])
        assert all(torch.equal(a, b) for a, b in zip(grads[0], grads[1]))


def test_signed_distance_with_gradients_equals_the_max_over_every_plane():
    """With gradients, ``signed_distance`` recomputes only the largest tangent plane's distance:
    value and gradient equal the max over all ``k`` planes, on random queries about a sphere's samples."""
    from bigrasp.grasp.geometry import NearestSearch, gather_rows
    rng = np.random.default_rng(2)
    for dtype in (torch.float32, torch.float64):
        n = rng.normal(size=(400, 3))
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        pts, nrm = torch.tensor(0.05 * n, dtype=dtype), torch.tensor(n, dtype=dtype)
        table = neighbour_table(0.05 * n)
        query = torch.tensor(rng.normal(0, 0.05, (16, 50, 3)), dtype=dtype, requires_grad=True)
        nearest = NearestSearch()("q", query, pts, table)
        idx = table[nearest]
        ref = ((query[:, :, None] - pts[idx]) * nrm[idx]).sum(-1).max(dim=-1).values
        got = signed_distance(query, pts, nrm, table, nearest)
        assert torch.equal(got, ref)
        w = torch.tensor(rng.normal(size=ref.shape), dtype=dtype)
        assert torch.equal(torch.autograd.grad((got * w).sum(), query)[0], torch.autograd.grad((ref * w).sum(), query)[0])
        assert torch.equal(gather_rows(pts, idx), pts[idx])
