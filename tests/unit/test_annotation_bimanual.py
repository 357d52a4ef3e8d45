import numpy as np
import pytest

from bigrasp.annotation.bimanual import BimanualConfig, bimanual_labels, count_marks, vote_labels
from bigrasp.annotation.boxes import OrientedBox
from bigrasp.annotation.toy_objects import toy_object
from bigrasp.errors import InputError
from bigrasp.objects.parts import PART_ID


def _box(center, half):
    return OrientedBox(np.asarray(center, float), np.eye(3), np.full(3, half))


@pytest.fixture(scope="module")
def grid():
    g = np.stack(np.meshgrid(*[np.linspace(0, 1, 11)] * 3, indexing="ij"), -1).reshape(-1, 3)
    return g, np.tile([0.0, 0.0, 1.0], (len(g), 1))


def test_thirty_identical_boxes_label_exactly_the_points_inside(grid):
    pts, nrm = grid
    right, left = _box([0.2, 0.5, 0.5], 0.15), _box([0.8, 0.5, 0.5], 0.15)
    r, q = count_marks([(right, left)] * 30, pts, nrm)
    labels = vote_labels(r, q, 30, 0.3)
    assert np.array_equal(labels == 1, right.contains(pts))
    assert np.array_equal(labels == 2, left.contains(pts))
    assert (labels == 1).sum() == 27  # 3 x 3 x 3 grid points in the box


def test_vote_threshold_and_ties():
    r = np.array([10, 9, 10, 10, 0, 12])
    q = np.array([0, 0, 10, 11, 10, 3])
    assert list(vote_labels(r, q, 30, 1 / 3)) == [1, 0, 0, 2, 2, 1]
    assert list(vote_labels(r, q, 30, 0.5)) == [0, 0, 0, 0, 0, 0]


def test_facing_box_skips_the_back_side():
    pts = np.array([[0.0, 0, 0], [0.0, 0, 0.001]])
    nrm = np.array([[1.0, 0, 0], [-1.0, 0, 0]])
    box = OrientedBox(np.zeros(3), np.eye(3), np.full(3, 0.01), facing=np.array([1.0, 0, 0]))
    assert list(box.contains(pts, nrm)) == [True, False]


@pytest.fixture(scope="module")
def mug():
    return toy_object("mug", 3000, np.random.default_rng(11))


def test_mug_right_on_handle_left_on_opposite_body(mug):
    res = bimanual_labels(mug.points, mug.normals, mug.part_ids, "mug", mug.center,
                          BimanualConfig(), np.random.default_rng(0))
    right, left = res.labels == 1, res.labels == 2
    assert right.sum() > 50 and left.sum() > 50
    handle = mug.part_ids == PART_ID["handle"]
    assert np.mean(right[handle]) > 0.8  # the handle is labelled right ...
    gap = np.min(np.linalg.norm(mug.points[right & ~handle, None] - mug.points[None, handle], axis=2), axis=1)
    assert np.mean(handle[right]) > 0.6
    assert np.all(gap < 0.03)  # ... and the other right points are the wall where it joins
    assert np.all(mug.part_ids[left] == PART_ID["body"])
    assert np.all(mug.points[left, 0] < 0)  # the handle is at +x, the left hand on the far side
    assert np.all(mug.normals[left, 0] < 0.2)  # the outer wall, not the inner wall behind it
    midpoint = 0.5 * (mug.points[right].mean(0) + mug.points[left].mean(0))
    assert np.linalg.norm((midpoint - mug.center)[:2]) < 0.02  # balanced about the gravity line
    assert len(res.boxes) == 30 and res.right_votes.max() <= 30


def test_kitchen_pot_uses_both_handles():
    pot = toy_object("kitchen_pot", 6000, np.random.default_rng(12))
    res = bimanual_labels(pot.points, pot.normals, pot.part_ids, "kitchen_pot", pot.center,
                          BimanualConfig(), np.random.default_rng(1))
    assert pot.points[res.labels == 1, 0].min() > 0.05
    assert pot.points[res.labels == 2, 0].max() < -0.05


def test_tool_left_hand_on_head():
    tool = toy_object("tool", 2000, np.random.default_rng(13))
    res = bimanual_labels(tool.points, tool.normals, tool.part_ids, "tool", tool.center,
                          BimanualConfig(), np.random.default_rng(2))
    assert np.mean(tool.part_ids[res.labels == 1] == PART_ID["handle"]) > 0.95
    assert np.mean(tool.part_ids[res.labels == 2] == PART_ID["head"]) > 0.9


def test_unknown_parts_fall_back_to_geometry(mug):
    ids = np.full(len(mug.points), -1)
    res = bimanual_labels(mug.points, mug.normals, ids, "mug", mug.center, BimanualConfig(),
                          np.random.default_rng(3))
    assert (res.labels == 1).any() and (res.labels == 2).any()


def test_same_seed_same_labels(mug):
    runs = [bimanual_labels(mug.points, mug.normals, mug.part_ids, "mug", mug.center,
                            BimanualConfig(), np.random.default_rng(s)) for s in (5, 5, 6)]
    assert np.array_equal(runs[0].right_votes, runs[1].right_votes)
    assert np.array_equal(runs[0].labels, runs[1].labels)
    assert not np.array_equal(runs[0].right_votes, runs[2].right_votes)


def test_bad_center_raises(mug):
    with pytest.raises(InputError):
        bimanual_labels(mug.points, mug.normals, mug.part_ids, "mug", [0, 0], BimanualConfig())


def test_vase_without_part_labels_is_held_at_the_top_and_bottom():
    vase = toy_object("vase", 3000, np.random.default_rng(14))
    res = bimanual_labels(vase.points, vase.normals, np.full(3000, -1), "vase", vase.center,
                          BimanualConfig(), np.random.default_rng(0))
    assert vase.points[res.labels == 1, 2].mean() > vase.center[2] + 0.05
    assert vase.points[res.labels == 2, 2].mean() < vase.center[2] - 0.05


def test_config_seed_is_used_without_rng(mug):
    a = bimanual_labels(mug.points, mug.normals, mug.part_ids, "mug", mug.center, BimanualConfig(seed=9))
    b = bimanual_labels(mug.points, mug.normals, mug.part_ids, "mug", mug.center, BimanualConfig(seed=9))
    assert np.array_equal(a.right_votes, b.right_votes) and np.array_equal(a.left_votes, b.left_votes)
