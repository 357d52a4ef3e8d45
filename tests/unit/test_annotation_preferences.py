import numpy as np
import pytest

from bigrasp.annotation.preferences import latent_preference, part_centrality, part_preference_table
from bigrasp.annotation.toy_objects import toy_object
from bigrasp.errors import InputError
from bigrasp.objects.parts import PART_ID


@pytest.fixture(scope="module")
def mug():
    return toy_object("mug", 3000, np.random.default_rng(3))


def test_handle_preferred_over_body_over_rim(mug):
    u = latent_preference(mug.points, mug.normals, mug.part_ids, "mug", mug.center)
    mean = {p: u[mug.part_ids == PART_ID[p]].mean() for p in ("handle", "body", "rim")}
    assert mean["handle"] > mean["body"] > mean["rim"]


def test_category_tables_differ():
    pan, mug_t = part_preference_table("pan"), part_preference_table("mug")
    assert pan[PART_ID["body"]] < mug_t[PART_ID["body"]]
    assert part_preference_table("kettle")[PART_ID["spout"]] < 0.2


def test_centrality_orders_points_within_a_part():
    # a straight "handle" along x: its middle is central, its ends are not
    pts = np.stack([np.linspace(0, 1, 101), np.zeros(101), np.zeros(101)], 1)
    ids = np.full(101, PART_ID["handle"])
    c = part_centrality(pts, ids)
    assert c[50] < c[25] < c[0]
    assert np.isclose(c.mean(), 1.0)  # normalised by the part's mean squared radius


def test_side_walls_beat_caps(mug):
    u = latent_preference(mug.points, mug.normals, mug.part_ids, "mug", mug.center)
    body = mug.part_ids == PART_ID["body"]
    wall = body & (np.abs(mug.normals[:, 2]) < 0.1) & (np.abs(mug.points[:, 2] - 0.05) < 0.01)
    floor = body & (mug.normals[:, 2] > 0.9)
    assert u[wall].mean() > u[floor].mean()


def test_unknown_parts_get_finite_values(mug):
    ids = np.full(len(mug.points), -1)
    u = latent_preference(mug.points, mug.normals, ids, "cad")
    assert np.all(np.isfinite(u)) and u.std() > 0


@pytest.mark.parametrize("bad", ["category", "shape", "part"])
def test_bad_input_raises(mug, bad):
    pts, nrm, ids, cat = mug.points, mug.normals, mug.part_ids, "mug"
    if bad == "category":
        cat = "spaceship"
    elif bad == "shape":
        pts = pts[:, :2]
    else:
        ids = ids.copy()
        ids[0] = 42
    with pytest.raises(InputError):
        latent_preference(pts, nrm, ids, cat)
