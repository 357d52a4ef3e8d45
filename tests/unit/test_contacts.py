import numpy as np
import pytest

from bigrasp.contacts import (ContactConfig, cluster_points, extract_contacts, mask_labels, saliency_mask,
                              split_shared_cluster)
from bigrasp.errors import InputError


def _two_blobs(seed=0, n_blob=150, n_rest=700):
    """Right blob at +x, left blob at -x (high saliency), low-saliency rest around z."""
    rng = np.random.default_rng(seed)
    right = rng.normal([0.8, 0, 0], 0.05, (n_blob, 3))
    left = rng.normal([-0.8, 0, 0], 0.05, (n_blob, 3))
    rest = rng.normal([0, 0, 0], 0.3, (n_rest, 3)) * [0.3, 1, 1]
    points = np.concatenate([right, left, rest])
    b = np.concatenate([rng.uniform(0.8, 1, n_blob), rng.uniform(0.8, 1, n_blob), rng.uniform(0, 0.2, n_rest)])
    labels = np.concatenate([np.ones(n_blob, int), np.full(n_blob, 2), np.zeros(n_rest, int)])
    return points, b, labels, n_blob


def test_mask_helpers():
    b = np.array([0.2, 0.5, 0.9])
    assert saliency_mask(b, 0.5).tolist() == [False, True, True]
    assert mask_labels([1, 2, 1], b, 0.5).tolist() == [0, 2, 1]


def test_two_blobs_give_left_and_right_contacts():
    points, b, labels, nb = _two_blobs()
    c = extract_contacts(points, b, labels, ContactConfig(seed=0))
    assert set(c.right_idx.tolist()) == set(range(nb))
    assert set(c.left_idx.tolist()) == set(range(nb, 2 * nb))
    assert len(c.rest_idx) == len(points) - 2 * nb
    assert c.right_center[0] == pytest.approx(0.8, abs=0.02)
    assert c.left_center[0] == pytest.approx(-0.8, abs=0.02)


def test_hands_follow_labels_not_position():
    points, b, labels, nb = _two_blobs()
    swapped = np.where(labels == 1, 2, np.where(labels == 2, 1, 0))
    c = extract_contacts(points, b, swapped)
    assert set(c.left_idx.tolist()) == set(range(nb))
    assert set(c.right_idx.tolist()) == set(range(nb, 2 * nb))


def test_hand_without_labels_falls_back_to_most_salient_remaining_cluster():
    points, b, labels, nb = _two_blobs()
    no_left = np.where(labels == 2, 0, labels)
    c = extract_contacts(points, b, no_left)
    assert set(c.right_idx.tolist()) == set(range(nb))
    assert set(c.left_idx.tolist()) == set(range(nb, 2 * nb))


def test_tau_filters_contacts_with_min_points_fallback():
    points, b, labels, nb = _two_blobs()
    b = b.copy()
    b[:10] = 0.45  # ten right-blob points below tau
    c = extract_contacts(points, b, labels, ContactConfig(tau=0.5))
    assert len(c.right_idx) == nb - 10 and not set(range(10)) & set(c.right_idx.tolist())
    c = extract_contacts(points, b, labels, ContactConfig(tau=1.5, min_points=7))
    assert len(c.right_idx) == 7 and len(c.left_idx) == 7
    assert b[c.right_idx].min() >= np.sort(b[:nb])[-7]


def test_deterministic_and_bad_input():
    points, b, labels, _ = _two_blobs(seed=3)
    a, c = extract_contacts(points, b, labels), extract_contacts(points, b, labels)
    assert np.array_equal(a.left_idx, c.left_idx) and np.array_equal(a.right_idx, c.right_idx)
    with pytest.raises(InputError):
        extract_contacts(points[:, :2], b, labels)
    with pytest.raises(InputError):
        extract_contacts(points, b[:-1], labels)


def test_split_shared_cluster_by_nearest_labelled_centroid():
    points = np.array([[1.0, 0, 0], [0.9, 0, 0], [0.6, 0, 0], [-1.0, 0, 0], [-0.4, 0, 0]])
    lab = np.array([1, 0, 0, 2, 0])
    right, left = split_shared_cluster(points, np.arange(5), lab)
    assert right.tolist() == [0, 1, 2] and left.tolist() == [3, 4]


def test_hands_in_one_kmeans_cluster_are_still_separated():
    """Both salient blobs are close together and far more salient than a widely spread rest, so
    K-means groups them into one cluster; the label split must still give one blob per hand."""
    rng = np.random.default_rng(1)
    right = rng.normal([0.15, 0, 0], 0.03, (60, 3))
    left = rng.normal([-0.15, 0, 0], 0.03, (60, 3))
    rest = np.concatenate([rng.normal([0, 0, 0.9], 0.1, (300, 3)), rng.normal([0, 0, -0.9], 0.1, (300, 3))])
    points = np.concatenate([right, left, rest])
    b = np.concatenate([np.ones(120), np.zeros(600)])
    labels = np.concatenate([np.ones(60, int), np.full(60, 2), np.zeros(600, int)])
    cfg = ContactConfig(saliency_scale=5.0)
    cl = cluster_points(points, b, cfg)
    assert len(set(cl[:120].tolist())) == 1          # the premise: one shared cluster
    c = extract_contacts(points, b, labels, cfg)
    assert set(c.right_idx.tolist()) == set(range(60))
    assert set(c.left_idx.tolist()) == set(range(60, 120))


def _screwdriver(n_handle=400, n_shaft=300, seed=0):
    """A bulky handle (x in [-1, 0], saliency ~1, all labelled right) and a thin shaft (x in (0, 1],
    saliency falling from 0.6 to 0.4, unlabelled): BCPN found no left-hand point."""
    rng = np.random.default_rng(seed)
    hx = rng.uniform(-1, 0, n_handle)
    handle = np.c_[hx, rng.normal(0, 0.25, (n_handle, 2))]
    sx = rng.uniform(0.02, 1, n_shaft)
    shaft = np.c_[sx, rng.normal(0, 0.03, (n_shaft, 2))]
    points = np.concatenate([handle, shaft])
    b = np.concatenate([rng.uniform(0.95, 1.0, n_handle), 0.6 - 0.2 * sx])
    labels = np.concatenate([np.ones(n_handle, int), np.zeros(n_shaft, int)])
    return points, b, labels


def test_hand_without_labels_keeps_its_distance_from_the_other_hand():
    points, b, labels = _screwdriver()
    cfg = ContactConfig()
    c = extract_contacts(points, b, labels, cfg)
    gap = np.linalg.norm(c.left_center - c.right_center)
    assert gap >= cfg.min_separation - 0.3        # not the right hand's spot on the handle
    far = np.linalg.norm(points[c.left_idx] - c.right_center, axis=1)
    assert (far >= cfg.min_separation).all()
    assert not (labels[c.left_idx] == 1).any()
    assert not set(c.left_idx.tolist()) & set(c.rest_idx.tolist())
    # without the rule (no separation) the left hand would sit inside the handle's salient region
    near = extract_contacts(points, b, labels, ContactConfig(min_separation=0.0))
    assert np.linalg.norm(near.left_center - near.right_center) < gap
    # and the mirror case: only left labels, the right hand keeps away
    mirror = extract_contacts(points, b, np.where(labels == 1, 2, 0), cfg)
    assert (np.linalg.norm(points[mirror.right_idx] - mirror.left_center, axis=1) >= cfg.min_separation).all()
