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
