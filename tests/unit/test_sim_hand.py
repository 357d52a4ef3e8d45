"""Lift test with the real anthropomorphic hands (bigrasp.hands): a two-hand clamp lifts a box,
a single hand touching a heavy box with its fingertips does not."""
import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from bigrasp.grasp.types import HandGrasp
from bigrasp.hands.model import build_hand, hand_joint_names
from bigrasp.hands.urdf import write_urdf
from bigrasp.sim.grip import grip_limits
from bigrasp.sim.lift import LiftConfig, lift_test
from bigrasp.sim.object_body import ObjectBodyConfig

HALF_X = 0.06          # box half width along x (the hands press the ±x faces)
PALM_FACE_Z = 0.0125   # volar palm face in the palm frame (palm box half thickness)


@pytest.fixture(scope="module")
def hands(tmp_path_factory):
    d = tmp_path_factory.mktemp("hands")
    urdfs = {s: write_urdf(build_hand(s), d / f"{s}.urdf") for s in ("right", "left")}
    masks = {s: grip_limits(build_hand(s), 4.0) for s in ("right", "left")}
    box = d / "box.obj"
    trimesh.creation.box(extents=(2 * HALF_X, 0.24, 0.12)).export(box)
    return d, urdfs, masks, box


def palm_on_face(side: str, sign: float, gap: float = 0.0) -> HandGrasp:
    """Palm normal (local +z) facing the box face x = sign * HALF_X, fingers (local +x) along +y,
    flat fingers (all joints 0); ``gap`` leaves the palm that far off the face."""
    z, x = np.array([-sign, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    quat = Rotation.from_matrix(np.stack([x, np.cross(z, x), z], 1)).as_quat()
    pos = np.array([sign * (HALF_X + PALM_FACE_Z + gap), -0.095, 0.0])
    return HandGrasp(side, pos, quat, np.zeros(len(hand_joint_names(side))),
                     contact_points=np.array([[sign * HALF_X, -0.05, 0.0]]),
                     contact_normals=np.array([[-sign, 0.0, 0.0]]))


def _cfg(d):
    return LiftConfig(object=ObjectBodyConfig(cache_dir=str(d / "cache")))


def test_two_hands_clamping_a_box_lift_it(hands):
    d, urdfs, masks, box = hands
    grasps = [palm_on_face("right", 1.0), palm_on_face("left", -1.0)]
    res = lift_test(box, grasps, urdfs, _cfg(d), mass=0.5, grips=masks, render_path=d / "clamp.png")
    assert res.success, res.to_dict()
    assert res.lift_height > 0.13 and res.tilt_deg < 15.0
    assert res.start_penetration <= 0.002 and res.joints_at_limit == 0
    assert 1.0 < res.grip_hold_over_weight < 100.0          # a human-scale grip, not a vice
    assert res.release_slip < 0.001 and res.release_turn_deg < 2.0
    assert res.n_contacts["right"] > 0 and res.n_contacts["left"] > 0
    assert (d / "clamp.png").is_file()


def test_single_fingertip_touch_on_heavy_box_fails(hands):
    d, urdfs, masks, box = hands
    grasp = palm_on_face("right", 1.0, gap=0.015)      # palm off the face: only curled fingers touch
    cfg = _cfg(d)
    res = lift_test(box, [grasp], urdfs, cfg, mass=5.0, grips=masks)
    assert not res.success
    assert res.lift_height < 0.05
