"""Kinematic hand placement before the lift (bigrasp.sim.placement) and the pad opposition term."""
import numpy as np
import pybullet as p
import pytest
import torch
import trimesh
from scipy.spatial.transform import Rotation

from bigrasp.grasp.energy import pad_opposition_energy
from bigrasp.hands.model import build_hand, flexion_mask
from bigrasp.hands.urdf import write_urdf
from bigrasp.sim import placement, scene
from bigrasp.sim.object_body import ObjectBodyConfig, load_object, prepare_object

HALF_X, PALM_FACE_Z = 0.06, 0.0125


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    d = tmp_path_factory.mktemp("place")
    box = d / "box.obj"
    trimesh.creation.box(extents=(2 * HALF_X, 0.24, 0.12)).export(box)
    cfg = ObjectBodyConfig(cache_dir=str(d / "cache"))
    return write_urdf(build_hand("right"), d / "right.urdf"), prepare_object(box, cfg, mass=0.5), cfg


def _palm_on_face(cid, urdf, depth):
    """Right palm facing the +x face with flat fingers, its volar face ``depth`` m inside the box."""
    z, x = np.array([-1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    quat = Rotation.from_matrix(np.stack([x, np.cross(z, x), z], 1)).as_quat()
    pos = np.array([HALF_X + PALM_FACE_Z - depth, -0.095, 0.0])
    return scene.load_hand(cid, "right", urdf, pos, quat, 20, 1.0), pos, z


def test_penetrating_hand_is_backed_out_to_the_clearance(world):
    urdf, asset, cfg = world
    with scene.direct_client(1 / 240, 10) as cid:
        obj = load_object(cid, asset, cfg, np.zeros(3))
        hand, pos, d = _palm_on_face(cid, urdf, depth=0.004)
        assert placement.min_distance(cid, hand.body, [obj], 0.01) < -0.002
        safe = placement.clear_hand(cid, hand, pos, d, [obj], clearance=0.001)
        assert placement.min_distance(cid, hand.body, [obj], 0.01) >= 0.001
        back = float(np.dot(pos - safe, d))                   # moved against the approach direction
        assert 0.004 <= back <= 0.008


def test_clear_hand_advances_until_the_clearance(world):
    urdf, asset, cfg = world
    with scene.direct_client(1 / 240, 10) as cid:
        obj = load_object(cid, asset, cfg, np.zeros(3))
        hand, pos, d = _palm_on_face(cid, urdf, depth=-0.006)  # 6 mm off the face
        safe = placement.clear_hand(cid, hand, pos, d, [obj], clearance=0.001, max_advance=0.01)
        assert 0.002 <= float(np.dot(safe - pos, d)) <= 0.006
        assert placement.min_distance(cid, hand.body, [obj], 0.01) >= 0.001


def test_preshape_and_closing_target_only_move_flexion_joints():
    model = build_hand("right")
    mask = flexion_mask(model)
    q = np.full(len(mask), 0.2)
    pre = placement.preshape(q, mask, 0.5, model.lower, model.upper)
    assert np.allclose(pre[mask], 0.1) and np.allclose(pre[~mask], 0.2)
    close = placement.closing_target(q, mask, model.lower, model.upper)
    assert np.allclose(close[mask], model.upper[mask]) and np.allclose(close[~mask], 0.2)


def test_palm_normal_is_local_z():
    quat = Rotation.from_euler("y", 90, degrees=True).as_quat()
    assert np.allclose(placement.palm_normal(quat), [1.0, 0.0, 0.0], atol=1e-9)


def test_pad_opposition_is_zero_when_thumb_faces_fingers_and_one_when_parallel():
    thumb = torch.tensor([True, False, False])
    fingers = torch.tensor([False, True, True])
    up, down = [0.0, 0.0, 1.0], [0.0, 0.0, -1.0]
    n = torch.tensor([[up, down, down], [down, down, down], [[1.0, 0, 0], down, down]])
    e = pad_opposition_energy(n, thumb, fingers)
    assert torch.allclose(e, torch.tensor([0.0, 1.0, 0.5]), atol=1e-6)
