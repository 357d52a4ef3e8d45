"""Baseline contact planners on simple shapes with known answers."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh

from bigrasp.errors import InputError
from bigrasp.grasp.planners import (PlannerConfig, antipodal_scores, force_closure_sampling_targets,
                                    longest_horizontal_axis, salient_seeds, single_hand_targets,
                                    two_slice_split_targets)


def _surface(extents, n=800, seed=0):
    mesh = trimesh.creation.box(extents=extents)
    pts, faces = trimesh.sample.sample_surface(mesh, n, seed=seed)
    return pts, mesh.face_normals[faces]


def _mean_inward(points, normals, targets):
    idx = [int(np.argmin(np.linalg.norm(points - t, axis=1))) for t in targets]
    n = -normals[idx].mean(axis=0)
    return n / np.linalg.norm(n)


def test_longest_horizontal_axis():
    pts, _ = _surface([0.1, 0.4, 0.2])
    assert abs(longest_horizontal_axis(pts)[1]) == pytest.approx(1.0, abs=1e-3)
    pts, _ = _surface([0.5, 0.1, 0.2])
    assert longest_horizontal_axis(pts)[0] == pytest.approx(1.0, abs=1e-3)   # signed toward +x


def test_antipodal_scores_known_values():
    p = np.array([[-1.0, 0, 0], [1.0, 0, 0], [0, 1.0, 0]])
    n = np.array([[-1.0, 0, 0], [1.0, 0, 0], [0, 1.0, 0]])          # outward normals of a ball
    assert antipodal_scores(p, n, np.array([0]), np.array([1]))[0] == pytest.approx(1.0)
    assert antipodal_scores(p, n, np.array([0]), np.array([2]))[0] == pytest.approx(np.sqrt(0.5), abs=1e-9)


def test_two_slice_split_puts_one_hand_on_each_half_of_a_long_box():
    pts, nrm = _surface([0.5, 0.12, 0.12])
    left, right = two_slice_split_targets(pts, nrm, np.random.default_rng(1), com=np.zeros(3))
    assert len(left) > 0 and len(right) > 0
    assert np.all(left[:, 0] < 0) and np.all(right[:, 0] >= 0)
    # the best pair across the halves is the two end faces (normals opposed along x)
    assert _mean_inward(pts, nrm, left) @ _mean_inward(pts, nrm, right) < -0.9


def test_force_closure_sampling_picks_opposed_separated_patches():
    pts, nrm = _surface([0.3, 0.15, 0.15])
    cfg = PlannerConfig(n_candidates=40)
    left, right = force_closure_sampling_targets(pts, nrm, np.random.default_rng(0), com=np.zeros(3), cfg=cfg)
    assert 0 < len(left) <= cfg.patch_points and 0 < len(right) <= cfg.patch_points
    assert np.linalg.norm(left.mean(0) - right.mean(0)) >= cfg.min_separation
    assert _mean_inward(pts, nrm, left) @ _mean_inward(pts, nrm, right) < -0.9
    assert left.mean(0) @ longest_horizontal_axis(pts) <= right.mean(0) @ longest_horizontal_axis(pts)


def test_single_hand_targets_are_the_top_saliency_region():
    pts, _ = _surface([0.2, 0.2, 0.2])
    peak = pts[17]
    sal = np.exp(-np.linalg.norm(pts - peak, axis=1) ** 2 / 0.02 ** 2)
    t = single_hand_targets(pts, sal, radius=0.03)
    assert len(t) > 3 and np.allclose(t[0], peak)
    assert np.all(np.linalg.norm(t - peak, axis=1) <= 0.03)
    with pytest.raises(InputError):
        single_hand_targets(pts, sal[:-1])
    near = pts[np.argsort(np.linalg.norm(pts - peak, axis=1))[6]]       # a given centre, the same rule
    other = single_hand_targets(pts, sal, radius=0.03, seed=int(np.flatnonzero((pts == near).all(1))[0]))
    assert len(other) > 3 and np.allclose(other[0], near) and not np.array_equal(other, t)
    assert np.all(np.linalg.norm(other - near, axis=1) <= 0.03)


def test_salient_seeds_are_spaced_most_salient_first_within_the_salient_region():
    pts, _ = _surface([0.2, 0.2, 0.2], n=3000)
    sal = np.exp(-np.linalg.norm(pts - pts[17], axis=1) ** 2 / 0.05 ** 2)
    seeds = salient_seeds(pts, sal, quantile=0.8, spacing=0.02, max_seeds=1000)
    assert seeds[0] == np.argmax(sal)
    assert np.all(np.diff(sal[seeds]) <= 0)                               # most salient first
    assert np.all(sal[seeds] >= np.quantile(sal, 0.8))                    # only the salient region
    gaps = np.linalg.norm(pts[seeds][:, None] - pts[seeds][None], axis=-1) + np.eye(len(seeds))
    assert gaps.min() >= 0.02                                             # spaced
    region = np.flatnonzero(sal >= np.quantile(sal, 0.8))                 # ... and covering the region
    assert np.linalg.norm(pts[region][:, None] - pts[seeds][None], axis=-1).min(1).max() < 0.02
    assert len(salient_seeds(pts, sal, quantile=0.8, spacing=0.02, max_seeds=5)) == 5
    with pytest.raises(InputError):
        two_slice_split_targets(pts[:, :2], pts[:, :2])
