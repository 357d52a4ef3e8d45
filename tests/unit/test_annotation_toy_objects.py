import numpy as np
import pytest

from bigrasp.annotation.toy_objects import toy_object
from bigrasp.errors import InputError
from bigrasp.objects.parts import CATEGORIES, PART_ID


@pytest.mark.parametrize("category", CATEGORIES)
def test_toy_objects_are_well_formed(category):
    obj = toy_object(category, 800, np.random.default_rng(0))
    assert obj.points.shape == (800, 3) and obj.normals.shape == (800, 3)
    assert np.allclose(np.linalg.norm(obj.normals, axis=1), 1.0)
    assert obj.part_ids.min() >= 0 and obj.category == category
    assert obj.center.shape == (3,)


def test_mug_handle_sits_at_plus_x():
    mug = toy_object("mug", 2000, np.random.default_rng(1))
    assert mug.points[mug.part_ids == PART_ID["handle"], 0].min() > 0.039


def test_unknown_category_raises():
    with pytest.raises(InputError):
        toy_object("boat")
