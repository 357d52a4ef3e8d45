"""Seating a synthesised hand on the collision shape (bigrasp.sim.placement)."""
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
from bigrasp.grasp.types import HandGrasp
from bigrasp.sim.lift import LiftConfig
from bigrasp.sim.object_body import ObjectBodyConfig, load_object, prepare_object

HALF_X, PALM_FACE_Z = 0.06, 0.0125


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    d = tmp_path_factory.mktemp("place")
    box = d / "box.obj"
    trimesh.creation.box(extents=(2 * HALF_X, 0.24, 0.12)).export(box)
    cfg = ObjectBodyConfig(cache_dir=str(d / "cache"))
    return write_urdf(build_hand("right"), d / "right.urdf"), prepare_object(box, cfg, mass=0.5), cfg, box


def asset_mesh(world):
    return world[3]


def _grasp(depth, joints=None):
    z, x = np.array([-1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    quat = Rotation.from_matrix(np.stack([x, np.cross(z, x), z], 1)).as_quat()
    pos = np.array([HALF_X + PALM_FACE_Z - depth, -0.095, 0.0])
    return HandGrasp("right", pos, quat, np.zeros(20) if joints is None else joints)


def _depth(urdf, asset, cfg, g):
    with scene.direct_client(1 / 240, 10) as cid:
        obj = load_object(cid, asset, cfg, np.zeros(3))
        hand = scene.load_hand(cid, "right", urdf, g.position, g.quaternion, 20, 1.0)
        scene.set_hand_joints(cid, hand, g.joints)
        return -placement.min_distance(cid, hand.body, [obj], 0.05)


def test_a_penetrating_palm_is_seated_on_the_surface(world, tmp_path):
    """A palm 6 mm inside the box backs off until it overlaps by at most ``depth`` (1 mm)."""
    urdf, asset, cfg, _ = world
    lift = LiftConfig(object=cfg)
    g = _grasp(0.006)
    assert _depth(urdf, asset, cfg, g) > 0.005
    (seated,), info = placement.seat_grasps(asset_mesh(world), [g], {"right": urdf}, lift, mass=0.5)
    assert _depth(urdf, asset, cfg, seated) <= 0.001 + 1e-6
    assert 4.0 <= info["right"]["back_mm"] <= 9.0
    back = float(np.dot(g.position - seated.position, [-1.0, 0.0, 0.0]))   # moved against the palm normal
    assert back == pytest.approx(info["right"]["back_mm"] / 1000.0, abs=1e-6)


def test_curled_fingers_inside_the_object_are_opened_and_closed_to_contact(world):
    """Fingers curled into the box open until clear, then close again until they touch."""
    urdf, asset, cfg, _ = world
    q = np.where(flexion_mask(build_hand("right")), 0.6, 0.0)
    g = _grasp(-0.001, q)
    assert _depth(urdf, asset, cfg, g) > 0.005
    (seated,), info = placement.seat_grasps(asset_mesh(world), [g], {"right": urdf}, LiftConfig(object=cfg), mass=0.5)
    assert _depth(urdf, asset, cfg, seated) <= 0.001 + 1e-6
    assert info["right"]["chains_opened"] >= 4 and info["right"]["chains_touching"] >= 4
    assert np.all(seated.joints <= q + 1e-9)


def test_a_hand_through_the_table_is_lifted_out_not_backed_off_sideways(world):
    """A palm facing the box from the side, its lower half through the table: the back-off goes
    up, and the seated hand overlaps the table by at most ``depth``."""
    urdf, asset, cfg, _ = world
    g = _grasp(-0.001)
    g = HandGrasp("right", g.position + [0.0, 0.0, -0.04], g.quaternion, g.joints)   # 2 cm above the table
    (seated,), info = placement.seat_grasps(asset_mesh(world), [g], {"right": urdf}, LiftConfig(object=cfg), mass=0.5)
    rise = seated.position[2] - g.position[2]
    assert rise > 0.01 and abs(seated.position[0] - g.position[0]) < 0.003         # up, not against the palm normal
    with scene.direct_client(1 / 240, 10) as cid:
        plane = scene.add_ground(cid, 1.0)
        hand = scene.load_hand(cid, "right", urdf, seated.position + [0.0, 0.0, -asset.z_min], seated.quaternion,
                               20, 1.0)
        scene.set_hand_joints(cid, hand, seated.joints)
        assert placement.min_distance(cid, hand.body, [plane], 0.05) >= -0.001 - 1e-6


def test_seating_off_returns_the_grasps_unchanged(world):
    urdf, asset, cfg, _ = world
    g = _grasp(0.006)
    out, info = placement.seat_grasps(asset_mesh(world), [g], {"right": urdf}, LiftConfig(object=cfg),
                                      cfg=placement.SeatConfig(enabled=False))
    assert out[0] is g and info == {}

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


def test_candidates_are_seated_with_the_contacts_the_simulator_sees(world):
    """``seat_candidates``: each candidate seated alone as ``seat_grasps`` seats it, with the
    collision shape's contacts (on the face the palm rests on, inward normals) and its overlap."""
    urdf, asset, cfg, box = world
    lift = LiftConfig(object=cfg)
    inside, far = _grasp(0.006), _grasp(-0.5)
    (cands,) = placement.seat_candidates(box, [[inside, far]], {"right": urdf}, lift, mass=0.5)
    (alone,), _ = placement.seat_grasps(box, [inside], {"right": urdf}, lift, mass=0.5)
    seated, away = cands
    assert seated.position == pytest.approx(alone.position, abs=1e-9)
    assert seated.joints == pytest.approx(alone.joints, abs=1e-9)
    assert 0.0 <= seated.penetration <= 0.001 + 1e-6
    assert len(seated.contact_points) >= 1
    assert seated.contact_points[:, 0] == pytest.approx(HALF_X, abs=0.003)      # on the +x face, mesh frame
    assert seated.contact_normals @ np.array([-1.0, 0.0, 0.0]) == pytest.approx(1.0, abs=0.05)
    assert len(seated.contact_links) == len(seated.contact_points)
    assert set(seated.contact_links) <= {lk.name for lk in build_hand("right").links} and "right_palm" in seated.contact_links
    palm = np.array([k == "right_palm" for k in seated.contact_links])
    assert len(seated.contact_push) == len(seated.contact_points) and np.isnan(seated.contact_push[palm]).all()
    assert len(away.contact_points) == 0 and away.penetration == 0.0
    assert away.position == pytest.approx(far.position)


def test_thumb_opposition_reads_the_links_and_normals_of_the_contacts():
    def g(links, normals):
        return HandGrasp("right", np.zeros(3), np.array([0, 0, 0, 1.0]), np.zeros(20),
                         contact_points=np.zeros((len(links), 3)), contact_normals=np.asarray(normals, float),
                         contact_links=links)
    pinch = g(["right_thumb_distal", "right_index_distal"], [[1, 0, 0], [-1, 0, 0]])
    assert placement.thumb_opposed(pinch) is True
    same_side = g(["right_thumb_distal", "right_palm"], [[1, 0, 0], [0.9, 0.1, 0]])
    assert placement.thumb_opposed(same_side) is False
    assert placement.thumb_opposed(g(["right_palm", "right_index_distal"], [[1, 0, 0], [-1, 0, 0]])) is False
    assert placement.thumb_opposed(g(["right_thumb_distal"], [[1, 0, 0]])) is False
    unknown = HandGrasp("right", np.zeros(3), np.array([0, 0, 0, 1.0]), np.zeros(20))
    assert placement.thumb_opposed(unknown) is None


def test_closing_push_tells_a_pad_pressed_on_from_a_finger_back_drawn_off(world):
    """A straight index finger: closing moves its distal pad along the pad's outward skin normal
    (torch FK of the same pose), so an object face there is pressed on (cosine near 1) and one on
    the finger's back is drawn off (near -1); the palm has no closing (NaN); the joints stay."""
    from bigrasp.hands.kinematics import TorchHand
    urdf = world[0]
    model = build_hand("right")
    k = next(i for i, c in enumerate(model.contact_candidates) if c.name.endswith("distal_pad") and "_index_" in c.name)
    link_name = model.contact_candidates[k].link
    pos, quat = np.array([0.0, 0.0, 0.3]), np.array([0.0, 0.0, 0.0, 1.0])
    hand_t = TorchHand(model, torch.float64)
    frames = hand_t.fk(torch.as_tensor(pos)[None], torch.eye(3, dtype=torch.float64)[None], torch.zeros(1, 20,
                                                                                                      dtype=torch.float64))
    pts, nrm = (t[0, k].numpy() for t in hand_t.candidates(frames))
    with scene.direct_client(1 / 240, 10) as cid:
        hand = scene.load_hand(cid, "right", urdf, pos, quat, 20, 1.0)
        link = next(j for j in range(p.getNumJoints(hand.body, physicsClientId=cid))
                    if p.getJointInfo(hand.body, j, physicsClientId=cid)[12].decode() == link_name)
        before = [p.getJointState(hand.body, j, physicsClientId=cid)[0] for j in hand.joints]
        push = placement.closing_push(cid, hand, np.stack([pts, pts, pts]), np.stack([nrm, -nrm, nrm]), [link, link, -1])
        after = [p.getJointState(hand.body, j, physicsClientId=cid)[0] for j in hand.joints]
    assert push[0] > 0.8 and push[1] < -0.8 and np.isnan(push[2])
    assert after == pytest.approx(before, abs=1e-12)


def test_the_grip_lp_can_leave_out_contacts_the_closing_draws_off():
    """Four contacts under a box carry it; drawn off by their fingers' closing and left out
    (``drawn_off_excluded``), nothing does; pressed on, or with the switch off, they still do."""
    from types import SimpleNamespace
    from bigrasp.grasp.study import GraspStudyConfig, drawn_off, pairing_grip
    corners = np.array([[x, y, -0.05] for x in (-0.03, 0.03) for y in (-0.03, 0.03)])
    rec = SimpleNamespace(points=corners, normals=np.tile([0.0, 0.0, -1.0], (4, 1)), center=np.zeros(3))

    def under(push):
        return HandGrasp("right", np.zeros(3), np.array([0, 0, 0, 1.0]), np.zeros(20), contact_points=corners,
                         contact_normals=np.tile([0.0, 0.0, 1.0], (4, 1)), contact_links=["right_index_distal"] * 4,
                         contact_push=np.full(4, push))
    on, off = GraspStudyConfig(drawn_off_excluded=True), GraspStudyConfig()
    assert drawn_off(under(-0.9), -0.25).all() and not drawn_off(under(0.9), -0.25).any()
    assert not drawn_off(under(float("nan")), -0.25).any()                    # the palm: kept
    assert pairing_grip([under(-0.9)], rec, on) == float("inf")
    assert np.isfinite(pairing_grip([under(0.9)], rec, on))
    assert np.isfinite(pairing_grip([under(-0.9)], rec, off))
    with pytest.raises(ValueError, match="drawn_off_below"):
        GraspStudyConfig(drawn_off_below=-2.0).validate()


def test_breakaway_curls_the_fingers_beyond_a_touching_phalanx_round_a_bar(tmp_path, world):
    """A bar lying across the proximal phalanges of a hand facing down: closing the chains as one
    stops every finger where its first phalanx meets the bar, straight beyond it; with breakaway
    the knuckles stop there too and the joints beyond close on, onto the bar or the table, and
    nothing ends deeper than ``depth``. A chain that meets nothing keeps where it was."""
    urdf, _, _, _ = world
    bar = trimesh.creation.cylinder(radius=0.012, height=0.2, sections=48)
    bar.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))   # along y, on the table
    bar.export(tmp_path / "bar.obj")
    lift = LiftConfig(object=ObjectBodyConfig(cache_dir=str(tmp_path / "cache")))
    down = np.stack([[1, 0, 0], [0, -1, 0], [0, 0, -1]], 1).astype(float)        # palm normal (local z) down
    # the bar's axis 23 mm along the index proximal phalanx from its knuckle, 4 mm below its capsule
    g = HandGrasp("right", np.array([-0.111, 0.0, 0.0255]), Rotation.from_matrix(down).as_quat(), np.zeros(20))
    model = build_hand("right")
    names = [j.name for j in model.joints]
    fingers = ("index", "middle", "ring", "little")
    mcp = [names.index(f"right_{f}_mcp") for f in fingers]
    beyond = [names.index(f"right_{f}_{j}") for f in fingers for j in ("pip", "dip")]
    (one,), _ = placement.seat_grasps(tmp_path / "bar.obj", [g], {"right": urdf}, lift, mass=0.2,
                                      cfg=placement.SeatConfig(breakaway=False))
    (brk,), info = placement.seat_grasps(tmp_path / "bar.obj", [g], {"right": urdf}, lift, mass=0.2,
                                         cfg=placement.SeatConfig(breakaway=True))
    assert np.all(one.joints[mcp] > 0.05) and np.allclose(one.joints[beyond], one.joints[mcp].repeat(2))
    assert np.allclose(brk.joints[mcp], one.joints[mcp])             # the knuckles stop where they met the bar
    assert np.all(brk.joints[beyond] > one.joints[beyond] + 0.1)     # the phalanges beyond curl on
    assert info["right"]["depth_mm"] <= 1.0 + 1e-6
    thumb = [names.index(n) for n in names if "thumb" in n]
    assert np.allclose(brk.joints[thumb], one.joints[thumb])
