"""Exact signed distance to a mesh (``bigrasp.grasp.mesh_distance``): closest-point regions, agreement
with trimesh's exact distance on a thin torus, the gradient, and the band of the optimiser's search."""
import numpy as np
import pytest
import torch
import trimesh

from bigrasp.grasp.mesh_distance import (EDGE_AB, EDGE_BC, EDGE_CA, FACE, VERT_A, VERT_B, VERT_C, MeshDistance,
                                         MeshSearch, closest_on_triangles)

A, B, C = np.array([0.0, 0, 0]), np.array([1.0, 0, 0]), np.array([0.0, 1, 0])


@pytest.mark.parametrize("p, want, region", [
    ((0.2, 0.2, 1.0), (0.2, 0.2, 0.0), FACE),
    ((-1.0, -1.0, 0.0), (0.0, 0.0, 0.0), VERT_A),
    ((2.0, -0.5, 0.3), (1.0, 0.0, 0.0), VERT_B),
    ((-0.2, 2.0, 0.0), (0.0, 1.0, 0.0), VERT_C),
    ((0.5, -1.0, 0.0), (0.5, 0.0, 0.0), EDGE_AB),
    ((1.0, 1.0, 0.0), (0.5, 0.5, 0.0), EDGE_BC),
    ((-1.0, 0.5, 0.0), (0.0, 0.5, 0.0), EDGE_CA),
])
def test_closest_point_on_a_triangle_in_each_region(p, want, region):
    c, r = closest_on_triangles(np.array([p], float), A[None], B[None], C[None])
    assert np.allclose(c[0], want) and r[0] == region


def test_signed_distance_matches_trimesh_on_a_thin_torus():
    """A 3 mm tube (a thin handle): every distance within 0.1 mm of trimesh's exact one, every sign right."""
    m = trimesh.creation.torus(major_radius=0.03, minor_radius=0.003, major_sections=64, minor_sections=16)
    q = np.random.default_rng(0).uniform(-0.04, 0.04, (3000, 3)) * [1, 1, 0.2]
    c, sign, _ = MeshDistance(m).closest(q)
    d = sign * np.linalg.norm(q - c, axis=1)
    ref = -trimesh.proximity.signed_distance(m, q)          # trimesh: positive inside
    assert (ref < 0).sum() > 50                              # the sample reaches inside the tube
    assert np.abs(d - ref).max() < 1e-4
    assert (np.sign(d) == np.sign(ref)).all()


def test_gradient_is_the_outward_normal():
    m = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    q = torch.tensor([[0.08, 0.01, -0.02], [0.03, 0.0, 0.0]], requires_grad=True)   # outside +x, inside
    sd, n = MeshDistance(m).signed_distance(q)
    sd.sum().backward()
    assert torch.allclose(sd, torch.tensor([0.03, -0.02]), atol=1e-6)
    assert torch.allclose(q.grad, torch.tensor([[1.0, 0, 0], [1.0, 0, 0]]), atol=1e-5)
    assert torch.allclose(n, torch.tensor([[1.0, 0, 0], [1.0, 0, 0]]), atol=1e-5)


def test_search_answers_near_queries_exactly_and_flags_far_ones():
    m = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    search = MeshSearch(MeshDistance(m), band=0.02)
    q = torch.tensor([[0.06, 0.0, 0.0], [0.2, 0.0, 0.0]], requires_grad=True)
    near, d, n = search.signed_distance("k", q)
    assert near.tolist() == [True, False] and torch.allclose(d, torch.tensor([0.01]), atol=1e-6)
    search.refresh = False                                  # cached triangles, moved query: still exact
    near, d, _ = search.signed_distance("k", q + torch.tensor([0.005, 0.001, 0.0]))
    assert torch.allclose(d, torch.tensor([0.015]), atol=1e-6)


def _closest_on_triangles_every_case(p, a, b, c):
    """Ericson's closest point with every case's point computed for every row and the earlier
    tests winning by being applied last (the reference of ``closest_on_triangles``)."""
    ab, ac, ap, bp, cp = b - a, c - a, p - a, p - b, p - c
    dot = lambda u, v: np.einsum("ij,ij->i", u, v)  # noqa: E731
    d1, d2, d3, d4, d5, d6 = dot(ab, ap), dot(ac, ap), dot(ab, bp), dot(ac, bp), dot(ab, cp), dot(ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        out = a + ab * (vb / denom)[:, None] + ac * (vc / denom)[:, None]
        region = np.full(len(p), FACE)
        degenerate = ~np.isfinite(out).all(axis=1)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        for mask, code, point in [
                ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), EDGE_BC, b + (c - b) * t_bc[:, None]),
                ((vb <= 0) & (d2 >= 0) & (d6 <= 0), EDGE_CA, a + ac * (d2 / (d2 - d6))[:, None]),
                ((d6 >= 0) & (d5 <= d6), VERT_C, c),
                ((vc <= 0) & (d1 >= 0) & (d3 <= 0), EDGE_AB, a + ab * (d1 / (d1 - d3))[:, None]),
                ((d3 >= 0) & (d4 <= d3), VERT_B, b),
                ((d1 <= 0) & (d2 <= 0), VERT_A, a)]:
            out, region = np.where(mask[:, None], point, out), np.where(mask, code, region)
    if degenerate.any():
        corners = np.stack([a[degenerate], b[degenerate], c[degenerate]], 1)
        k = np.argmin(((corners - p[degenerate, None]) ** 2).sum(-1), axis=1)
        out[degenerate] = corners[np.arange(len(k)), k]
        region[degenerate] = np.array([VERT_A, VERT_B, VERT_C])[k]
    return out, region


def test_closest_points_equal_the_every_case_reference_and_repeated_faces_change_nothing():
    """``closest_on_triangles`` computes each case's point for its own rows, ``closest_among`` tests
    a face listed twice once: both equal the plain reference bit for bit (random queries about a
    mesh, degenerate triangles included; every face listed k times against the faces as listed)."""
    rng = np.random.default_rng(4)
    m = trimesh.creation.annulus(r_min=0.02, r_max=0.04, height=0.03, sections=24)
    md = MeshDistance(m, spacing=0.004)
    s, _ = trimesh.sample.sample_surface(m, 3000, seed=2)
    q = np.concatenate([s + rng.normal(0, 0.004, s.shape), rng.uniform(-0.06, 0.06, (2000, 3)), m.vertices])
    _, idx = md.tree.query(q, k=md.k)
    faces = md.sample_face[idx]
    faces[::3, 1] = faces[::3, 0]                                        # repeats
    tri = md.tri[faces.reshape(-1)].copy()
    tri[::17, 2] = tri[::17, 1]                                          # zero-area triangles
    tri[::19, 1] = tri[::19, 0]
    qq = np.repeat(q, faces.shape[1], axis=0)
    with np.errstate(all="ignore"):
        got = closest_on_triangles(qq, tri[:, 0], tri[:, 1], tri[:, 2])
        ref = _closest_on_triangles_every_case(qq, tri[:, 0], tri[:, 1], tri[:, 2])
    assert set(np.unique(ref[1])) == {FACE, EDGE_AB, EDGE_BC, EDGE_CA, VERT_A, VERT_B, VERT_C}
    assert np.array_equal(got[0], ref[0]) and np.array_equal(got[1], ref[1])
    c, region = _closest_on_triangles_every_case(qq, *(md.tri[faces.reshape(-1), i] for i in range(3)))
    d2 = ((c - qq) ** 2).sum(-1).reshape(faces.shape)
    best = np.argmin(d2, axis=1)
    want = c.reshape(*faces.shape, 3)[np.arange(len(q)), best]
    got_c, _, _ = md.closest_among(q, faces)
    assert np.array_equal(got_c, want)
