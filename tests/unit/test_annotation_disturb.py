import numpy as np
import pytest

from bigrasp.annotation.bimanual import BimanualConfig, bimanual_labels
from bigrasp.annotation.disturb import disturbed_user_mask, disturbed_vote_threshold
from bigrasp.annotation.toy_objects import toy_object
from bigrasp.objects.parts import PART_ID


@pytest.mark.parametrize("n_users, expected", [(40, 30), (30, 23), (4, 3), (8, 6)])
def test_three_to_one_ratio(n_users, expected):
    mask = disturbed_user_mask(n_users, 3.0, np.random.default_rng(0))
    assert mask.sum() == expected and (~mask).sum() == n_users - expected


def test_disturbed_users_are_drawn_at_random():
    masks = [disturbed_user_mask(40, 3.0, np.random.default_rng(s)) for s in range(3)]
    assert not np.array_equal(masks[0], masks[1])
    assert np.array_equal(masks[0], disturbed_user_mask(40, 3.0, np.random.default_rng(0)))


def test_threshold_scales_to_one_group():
    assert disturbed_vote_threshold(0.3, 3.0) == pytest.approx(0.075)


@pytest.fixture(scope="module")
def runs():
    mug = toy_object("mug", 3000, np.random.default_rng(21))
    cfg = BimanualConfig(n_users=40)
    args = (mug.points, mug.normals, mug.part_ids, "mug", mug.center, cfg)
    clean = bimanual_labels(*args, rng=np.random.default_rng(4))
    noisy = bimanual_labels(*args, rng=np.random.default_rng(4), disturbed=True)
    return mug, clean, noisy


def test_only_disturbed_users_boxes_move(runs):
    _, clean, noisy = runs
    assert noisy.disturbed_users.sum() == 30
    for user, moved in enumerate(noisy.disturbed_users):
        same = np.allclose(clean.boxes[user][0].center, noisy.boxes[user][0].center)
        assert same != moved


def test_disturbed_labels_keep_the_accurate_spot_and_add_scrambled_ones(runs):
    mug, clean, noisy = runs
    handle = mug.part_ids == PART_ID["handle"]
    assert np.mean(noisy.labels[handle] == 1) > 0.5  # the accurate quarter still shows
    accurate = clean.labels > 0
    scrambled = (noisy.labels > 0) & ~accurate
    assert scrambled.sum() > 1.5 * accurate.sum()  # most labelled area is now scrambled
    assert noisy.labels.max() <= 2 and noisy.labels.min() >= 0


def test_disturbed_mode_is_deterministic(runs):
    mug, _, noisy = runs
    again = bimanual_labels(mug.points, mug.normals, mug.part_ids, "mug", mug.center,
                            BimanualConfig(n_users=40), np.random.default_rng(4), disturbed=True)
    assert np.array_equal(again.labels, noisy.labels)
