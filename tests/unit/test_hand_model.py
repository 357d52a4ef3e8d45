"""The open anthropomorphic hand: structure, handedness, URDF + PyBullet agreement of the torch FK."""
from __future__ import annotations

import numpy as np
import pybullet
import pytest
import torch
from scipy.spatial.transform import Rotation

from bigrasp.errors import InputError
from bigrasp.hands.kinematics import TorchHand, forward_kinematics, quat_xyzw_to_matrix
from bigrasp.hands.model import MIRROR, build_hand, hand_joint_names, squeeze_joints
from bigrasp.hands.picture import save_hands_picture
from bigrasp.hands.urdf import palm_frame_to_pybullet_base, pybullet_base_to_palm_frame, write_urdf


def test_twenty_dof_with_mano_like_structure():
    for side in ("right", "left"):
        names = hand_joint_names(side)
        assert len(names) == 20 and all(n.startswith(side + "_") for n in names)
        for f in ("index", "middle", "ring", "little"):
            assert [n for n in names if f"_{f}_" in n] == [f"{side}_{f}_{j}" for j in ("mcp_abd", "mcp", "pip", "dip")]
        assert [n for n in names if "_thumb_" in n] == [f"{side}_thumb_{j}" for j in ("cmc_abd", "cmc", "mcp", "ip")]


def test_human_dimensions():
    m = build_hand("right")
    assert np.allclose(2 * m.palm_half_extents, [0.09, 0.08, 0.025])
    seg = {c.link: np.linalg.norm(c.p1 - c.p0) + (c.radius if c.link.endswith("distal") else 0) for c in m.capsules}
    middle = seg["right_middle_proximal"] + seg["right_middle_middle"] + seg["right_middle_distal"]
    assert 0.09 < middle < 0.11          # middle finger ~ 10 cm (hand length 19 cm - palm 9 cm)
    assert seg["right_little_proximal"] < seg["right_index_proximal"] < seg["right_middle_proximal"]
    assert all(lk.mass > 0 and np.all(lk.inertia > 0) for lk in m.links)
    assert len(m.contact_candidates) == 20
    assert all(np.isclose(np.linalg.norm(c.normal), 1.0) for c in m.contact_candidates)


def _fk(side, pos, rot, q):
    hand = TorchHand(build_hand(side), torch.float64)
    frames = hand.fk(torch.tensor(pos)[None], torch.tensor(rot)[None], torch.tensor(q)[None])
    return hand, frames


def test_handedness_thumb_on_opposite_sides():
    rot = Rotation.from_euler("xyz", [0.3, -0.7, 1.1]).as_matrix()
    for side, sign in (("right", 1.0), ("left", -1.0)):
        hand, frames = _fk(side, np.zeros(3), rot, np.zeros(20))
        tip = frames[0, hand.link_names.index(f"{side}_thumb_distal"), :3, 3].numpy()
        centre, normal = (t[0].numpy() for t in hand.palm_pose(frames))
        distal = rot[:, 0]
        # right hand: with fingers along x and the palm normal z, the thumb lies along x cross z
        assert sign * np.dot(tip - centre, np.cross(distal, normal)) > 0.03


def test_left_hand_is_the_mirror_image():
    q = np.random.default_rng(3).uniform(build_hand("right").lower, build_hand("right").upper)
    hr, fr = _fk("right", np.zeros(3), np.eye(3), q)
    hl, fl = _fk("left", np.zeros(3), np.eye(3), q)
    pr = fr[0, :, :3, 3].numpy()
    pl = fl[0, :, :3, 3].numpy()
    assert np.allclose(pl, pr @ MIRROR, atol=1e-12)


@pytest.mark.parametrize("side", ["right", "left"])
def test_fk_agrees_with_pybullet(side, tmp_path):
    m = build_hand(side)
    path = write_urdf(m, tmp_path / f"{side}.urdf")
    cid = pybullet.connect(pybullet.DIRECT)
    try:
        body = pybullet.loadURDF(str(path), useFixedBase=True, flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
                                 physicsClientId=cid)
        assert pybullet.getNumJoints(body, physicsClientId=cid) == 20
        rng = np.random.default_rng(0)
        worst = 0.0
        for _ in range(5):
            pos = rng.uniform(-0.3, 0.3, 3)
            quat = Rotation.random(random_state=rng.integers(1 << 30)).as_quat()
            q = rng.uniform(m.lower, m.upper)
            pybullet.resetBasePositionAndOrientation(body, *palm_frame_to_pybullet_base(m, pos, quat),
                                                     physicsClientId=cid)
            for i in range(20):
                name = pybullet.getJointInfo(body, i, physicsClientId=cid)[1].decode()
                pybullet.resetJointState(body, i, q[m.joint_names.index(name)], physicsClientId=cid)
            frames = forward_kinematics(m, torch.tensor(pos)[None], torch.tensor(quat)[None], torch.tensor(q)[None])
            for i in range(20):
                child = pybullet.getJointInfo(body, i, physicsClientId=cid)[12].decode()
                state = pybullet.getLinkState(body, i, computeForwardKinematics=True, physicsClientId=cid)
                worst = max(worst, np.abs(np.array(state[4]) - frames[child][0, :3, 3].numpy()).max())
                r_pb = np.array(pybullet.getMatrixFromQuaternion(state[5])).reshape(3, 3)
                assert np.allclose(r_pb, frames[child][0, :3, :3].numpy(), atol=1e-6)
            base = pybullet.getBasePositionAndOrientation(body, physicsClientId=cid)
            assert np.allclose(pybullet_base_to_palm_frame(m, *base)[0], pos, atol=1e-6)
        assert worst < 1e-5
    finally:
        pybullet.disconnect(cid)


def test_quaternion_and_gradients_flow():
    q = torch.tensor([[0.1, -0.2, 0.3, 0.9]], dtype=torch.float64)
    assert np.allclose(quat_xyzw_to_matrix(q)[0].numpy(), Rotation.from_quat(q[0].numpy()).as_matrix())
    m = build_hand("right")
    joints = torch.zeros(1, 20, dtype=torch.float64, requires_grad=True)
    frames = forward_kinematics(m, torch.zeros(1, 3, dtype=torch.float64), q, joints)
    frames["right_index_distal"][0, 2, 3].backward()   # flexing moves the fingertip toward the palm side
    assert joints.grad[0, m.joint_names.index("right_index_mcp")] != 0


def test_squeeze_joints_closes_flexion_only_within_limits():
    m = build_hand("right")
    out = squeeze_joints(m, np.zeros(20), 0.3)
    abd = [i for i, n in enumerate(m.joint_names) if n.endswith("_abd")]
    assert np.all(out[abd] == 0) and np.all(out <= m.upper) and out.max() == pytest.approx(0.3)


def test_bad_side_and_picture(tmp_path):
    with pytest.raises(InputError):
        build_hand("middle")
    path = save_hands_picture(tmp_path / "hands.png")
    assert path.stat().st_size > 10_000


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_fk_equals_the_joint_by_joint_chain_with_its_gradient(dtype):
    """``TorchHand.fk`` forms every joint's local transform in one batch; frames and gradients are
    the very same as the chain built joint by joint (T_parent @ (A + sin q S + (1 - cos q) C))."""
    for side in ("right", "left"):
        hand = TorchHand(build_hand(side), dtype)
        rng = np.random.default_rng(11)
        B = 32
        pos = torch.tensor(rng.normal(0, 0.1, (B, 3)), dtype=dtype, requires_grad=True)
        rot = torch.tensor(Rotation.random(B, random_state=1).as_matrix(), dtype=dtype, requires_grad=True)
        q = torch.tensor(rng.uniform(-0.5, 1.5, (B, 20)), dtype=dtype, requires_grad=True)

        def chain():
            bottom = pos.new_tensor([0.0, 0.0, 0.0, 1.0]).expand(B, 1, 4)
            frames = [None] * len(hand.link_names)
            frames[0] = torch.cat([torch.cat([rot, pos[:, :, None]], dim=2), bottom], dim=1)
            sin, omc = torch.sin(q), 1.0 - torch.cos(q)
            for i, (p, c) in enumerate(zip(hand.parent_idx, hand.child_idx)):
                a, s, k2 = hand.joint_terms[i]
                frames[c] = frames[p] @ (a + sin[:, i, None, None] * s + omc[:, i, None, None] * k2)
            return torch.stack(frames, dim=1)
        w = torch.tensor(rng.normal(size=(B, len(hand.link_names), 4, 4)), dtype=dtype)
        got, ref = hand.fk(pos, rot, q), chain()
        assert torch.equal(got, ref)
        g_got = torch.autograd.grad((got * w).sum(), [pos, rot, q])
        g_ref = torch.autograd.grad((ref * w).sum(), [pos, rot, q])
        assert all(torch.equal(a, b) for a, b in zip(g_got, g_ref))
