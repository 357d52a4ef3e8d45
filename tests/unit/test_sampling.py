"""Blue-noise surface sampling: exact counts, even spread, outward unit normals, part ids."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from bigrasp.objects.parts import UNKNOWN_PART
from bigrasp.objects.sampling import (
    mean_nearest_neighbour_distance,
    min_distance_ratio,
    sample_surface,
    sample_uniform_surface,
    weighted_sample_elimination,
)


@pytest.fixture(scope="module")
def sphere() -> trimesh.Trimesh:
    return trimesh.creation.icosphere(subdivisions=4, radius=1.0)


@pytest.mark.parametrize("n", [1, 37, 1000, 5000])
def test_exactly_n_points(sphere, n):
    sample = sample_surface(sphere, n, seed=3)
    assert sample.points.shape == (n, 3) and sample.normals.shape == (n, 3)
    assert sample.part_ids.shape == (n,) and sample.face_index.shape == (n,)
    assert len(np.unique(sample.points, axis=0)) == n


def test_spread_is_much_more_even_than_uniform_random(sphere):
    sample = sample_surface(sphere, 5000, seed=0)
    ratio = min_distance_ratio(sample.points, sphere, seed=0)
    assert ratio > 1.3
    rng = np.random.default_rng(1)
    uniform, _ = sample_uniform_surface(sphere, 5000, rng)
    assert 0.9 < min_distance_ratio(uniform, sphere, seed=0) < 1.1
    # the closest pair is far apart too, not only the mean: a Poisson-disk property
    d, _ = cKDTree(sample.points).query(sample.points, k=2)
    d_uniform, _ = cKDTree(uniform).query(uniform, k=2)
    assert d[:, 1].min() > 10 * d_uniform[:, 1].min()


def test_points_lie_on_the_surface_with_outward_unit_normals(sphere):
    sample = sample_surface(sphere, 2000, seed=0)
    radius = np.linalg.norm(sample.points, axis=1)
    assert radius.max() <= 1.0 + 1e-9 and radius.min() > 0.99  # on the inscribed facets
    assert np.allclose(np.linalg.norm(sample.normals, axis=1), 1.0)
    assert np.all(np.einsum("ij,ij->i", sample.normals, sample.points / radius[:, None]) > 0.99)
    assert np.allclose(sample.normals, sphere.face_normals[sample.face_index])


def test_area_is_covered_in_proportion():
    box = trimesh.creation.box((1.0, 2.0, 4.0))
    sample = sample_surface(box, 4000, seed=0)
    normals = np.round(box.face_normals[sample.face_index]).astype(int)
    share_x = np.mean(np.abs(normals[:, 0]) == 1)  # the two 2 x 4 faces: 8 / 28 of the area
    assert share_x == pytest.approx(16 / 28, abs=0.02)


def test_part_ids_follow_the_faces(sphere):
    face_parts = (sphere.triangles_center[:, 2] > 0).astype(int) * 6  # top half "head"
    sample = sample_surface(sphere, 1000, seed=0, face_parts=face_parts)
    assert np.array_equal(sample.part_ids, face_parts[sample.face_index])
    assert np.mean((sample.part_ids == 6) == (sample.points[:, 2] > 0)) > 0.98
    unlabelled = sample_surface(sphere, 100, seed=0)
    assert np.all(unlabelled.part_ids == UNKNOWN_PART)
    with pytest.raises(ValueError):
        sample_surface(sphere, 10, face_parts=face_parts[:-1])


def test_seeded(sphere):
    a = sample_surface(sphere, 500, seed=4)
    b = sample_surface(sphere, 500, seed=4)
    c = sample_surface(sphere, 500, seed=5)
    assert np.array_equal(a.points, b.points)
    assert not np.array_equal(a.points, c.points)


def _reference_elimination(points: np.ndarray, n: int, area: float) -> np.ndarray:
    """Yuksel 2015 one sample at a time (plain and slow): remove the heaviest, update, repeat."""
    r_max = np.sqrt(area / (2 * np.sqrt(3) * n))
    r_min = r_max * (1 - (n / len(points)) ** 1.5) * 0.65
    d = np.linalg.norm(points[:, None] - points[None], axis=2)
    w = np.where(d < 2 * r_max, (1 - np.maximum(d, r_min) / (2 * r_max)) ** 8, 0.0)
    np.fill_diagonal(w, 0.0)
    alive = np.ones(len(points), bool)
    weight = w.sum(axis=1)
    for _ in range(len(points) - n):
        i = np.argmax(np.where(alive, weight, -np.inf))
        alive[i] = False
        weight -= w[:, i]
    return np.flatnonzero(alive)


def test_vectorised_elimination_matches_the_sequential_reference_quality():
    rng = np.random.default_rng(0)
    square = np.c_[rng.random((1500, 2)), np.zeros(1500)]  # unit square, area 1
    fast = weighted_sample_elimination(square, 150, 1.0, np.random.default_rng(0))
    slow = _reference_elimination(square, 150, 1.0)
    assert len(fast) == len(slow) == 150
    fast_nn = mean_nearest_neighbour_distance(square[fast])
    slow_nn = mean_nearest_neighbour_distance(square[slow])
    assert fast_nn == pytest.approx(slow_nn, rel=0.05)
