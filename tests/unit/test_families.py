"""Tests for the parametric object families (bigrasp.objects.families)."""
from __future__ import annotations

import numpy as np
import pytest

from bigrasp.objects.families import FAMILIES, generate_object
from bigrasp.objects.parts import CATEGORIES, PART_ID, PART_NAMES, PartMesh

REQUIRED = {
    "mug": {"body", "rim", "handle"}, "pot": {"body", "rim", "handle"}, "pan": {"body", "rim", "handle"},
    "tool": {"handle", "head"}, "kitchen_pot": {"body", "rim", "handle"}, "vase": {"body", "neck", "rim", "base"},
    "kettle": {"body", "handle", "spout", "lid", "knob"}, "cad": {"body", "flange"},
}


def test_registry_covers_the_paper_categories():
    assert tuple(FAMILIES) == CATEGORIES


def test_unknown_category_names_the_choices():
    with pytest.raises(ValueError, match="kitchen_pot"):
        generate_object("toaster", 0)


@pytest.mark.parametrize("category", CATEGORIES)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_object_is_watertight_labelled_and_resting(category, seed):
    pm = generate_object(category, seed)
    assert isinstance(pm, PartMesh)
    assert pm.name == f"{category}_{seed:04d}" and pm.category == category and pm.seed == seed
    assert pm.mesh.is_watertight and pm.mesh.volume > 0
    assert REQUIRED[category] <= set(pm.parts_present())
    assert pm.face_parts.min() >= 0 and pm.face_parts.max() < len(PART_NAMES)
    assert abs(pm.mesh.bounds[0, 2]) < 1e-6  # resting on z = 0
    assert 0.05 < pm.mesh.extents.max() < 0.6  # household scale, metres
    assert 300 <= len(pm.mesh.faces) <= 20000
    assert all(isinstance(v, (float, str)) for v in pm.params.values())


@pytest.mark.parametrize("category", CATEGORIES)
def test_same_seed_same_object(category):
    a, b = generate_object(category, 7), generate_object(category, 7)
    assert np.array_equal(a.mesh.vertices, b.mesh.vertices) and np.array_equal(a.face_parts, b.face_parts)


@pytest.mark.parametrize("category", CATEGORIES)
def test_twenty_seeds_give_twenty_different_objects(category):
    objs = [generate_object(category, s) for s in range(20)]
    params = {tuple(sorted(o.params.items())) for o in objs}
    assert len(params) == 20
    ext = np.array([o.mesh.extents for o in objs])  # (20, 3)
    vol = np.array([o.mesh.volume for o in objs])
    for i in range(20):
        for j in range(i):
            differs = np.abs(ext[i] - ext[j]).max() > 1e-3 or abs(vol[i] - vol[j]) > 0.01 * max(vol[i], vol[j])
            assert differs, f"{category} seeds {i} and {j} look the same"
    assert ext.max(axis=0).max() > 1.1 * ext.min(axis=0).min()


def _centroids(pm: PartMesh, part: str) -> np.ndarray:
    return pm.mesh.triangles_center[pm.face_parts == PART_ID[part]]


def test_mug_rim_is_the_top_band():
    pm = generate_object("mug", 4)
    top = pm.mesh.vertices[:, 2].max()
    band = pm.params["rim_band"]
    assert _centroids(pm, "rim")[:, 2].min() > pm.params["height"] - band - 1e-3
    assert _centroids(pm, "body")[:, 2].max() < top - band + 1e-3 + 1e-9


@pytest.mark.parametrize("seed", range(4))
def test_kitchen_pot_has_two_opposite_handles(seed):
    pm = generate_object("kitchen_pot", seed)
    x = _centroids(pm, "handle")[:, 0]
    r = pm.params["r_bottom"]
    assert (x > r * 0.9).any() and (x < -r * 0.9).any()


def test_kettle_side_handle_is_opposite_the_spout():
    seed = next(s for s in range(40) if generate_object("kettle", s).params["handle_style"] == "side")
    pm = generate_object("kettle", seed)
    assert _centroids(pm, "spout")[:, 0].mean() > 0 > _centroids(pm, "handle")[:, 0].mean()


def test_vase_has_no_handle_and_neck_above_belly():
    pm = generate_object("vase", 3)
    assert "handle" not in pm.parts_present()
    assert _centroids(pm, "neck")[:, 2].min() > _centroids(pm, "base")[:, 2].max()


def test_pan_is_shallow_with_long_handle():
    pm = generate_object("pan", 5)
    ext = pm.mesh.extents
    assert ext[2] < 0.3 * ext[0]
    handle_x = _centroids(pm, "handle")[:, 0]
    assert handle_x.max() - pm.params["r_top"] > 0.12


def test_open_mug_is_hollow():
    pm = generate_object("mug", 2)
    outer = np.pi * pm.params["r_bottom"] ** 2 * pm.params["height"]
    assert pm.mesh.volume < 0.6 * outer  # a solid cup would fill most of its cylinder
