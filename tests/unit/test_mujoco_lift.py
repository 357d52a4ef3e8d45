"""MuJoCo lift test (the PyBullet lift test's second opinion) with the real 20-joint hands."""
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch
import trimesh
from scipy.spatial.transform import Rotation

from bigrasp.errors import InputError
from bigrasp.grasp.types import HandGrasp
from bigrasp.hands.kinematics import TorchHand
from bigrasp.hands.model import build_hand, hand_joint_names
from bigrasp.sim.grip import grip_limits
from bigrasp.sim.lift import LiftConfig
from bigrasp.sim.mujoco_lift import MujocoLiftParams, build_model, mujoco_lift_test
from bigrasp.sim.object_body import ObjectAsset, ObjectBodyConfig, prepare_object

PALM_HALF_THICKNESS = 0.0125      # the palm box's half thickness: its volar face is at base z = +0.0125


def box_asset(folder: Path, extents, mass: float) -> ObjectAsset:
    """A box centred on the mesh origin as its own single convex hull (exact faces, no VHACD voxels)."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "hull_000.obj"
    trimesh.creation.box(extents=extents).export(path)
    e = np.asarray(extents, float)
    inertia = np.diag(mass / 12.0 * np.array([e[1]**2 + e[2]**2, e[0]**2 + e[2]**2, e[0]**2 + e[1]**2]))
    return ObjectAsset(urdf_path=folder / "box.urdf", hull_paths=[path], mass=mass, volume=float(np.prod(e)),
                       center_of_mass=np.zeros(3), inertia=inertia, z_min=-e[2] / 2, method="convex_hull",
                       cache_hit=False)


def frame_quat(x_axis, z_axis) -> np.ndarray:
    """xyzw of the base frame whose +x (fingers) and +z (palm normal) are the given world axes."""
    x, z = np.asarray(x_axis, float), np.asarray(z_axis, float)
    return Rotation.from_matrix(np.stack([x, np.cross(z, x), z], axis=1)).as_quat()


def facing_palms(half_y: float, inside: float, z: float = 0.012, q=None) -> list[HandGrasp]:
    """Right palm on the -y face, left palm on the +y face, palms facing each other, fingers along
    +x; each palm ``inside`` m into the box (negative: off it)."""
    q = np.zeros(20) if q is None else q
    out = []
    for side, s in (("right", -1.0), ("left", 1.0)):
        pos = np.array([-0.045, s * (half_y + PALM_HALF_THICKNESS - inside), z])
        out.append(HandGrasp(side, pos, frame_quat([1, 0, 0], [0, -s, 0]), q.copy()))
    return out


# A 10 x 6 x 16 cm box held by two hands whose fingers hook around its x faces: the right hand on
# the -y face (fingers +x, wrapping the +x face), the left hand on the +y face (fingers -x, wrapping
# the -x face), palms 1 mm off the y faces. MCP angles found by bisection so that each finger's
# capsules touch the box (0.2 mm inside; the little finger's knuckle 0.23 mm) with PIP = DIP = 0.2.
WRAP_EXTENTS = (0.10, 0.06, 0.16)
WRAP_Q = np.array([0.0, 1.3911, 0.2, 0.2, 0.0, 1.5134, 0.2, 0.2, 0.0, 1.2502, 0.2, 0.2,
                   0.0, 0.8, 0.2, 0.2, 0.0, -0.2, 0.0, 0.0])


def wrapping_grasps() -> list[HandGrasp]:
    y = WRAP_EXTENTS[1] / 2 + PALM_HALF_THICKNESS + 0.001
    return [HandGrasp("right", np.array([-0.031, -y, 0.03]), frame_quat([1, 0, 0], [0, 1, 0]), WRAP_Q.copy()),
            HandGrasp("left", np.array([0.031, y, 0.03]), frame_quat([-1, 0, 0], [0, -1, 0]), WRAP_Q.copy())]


@pytest.fixture(scope="module")
def cube(tmp_path_factory) -> ObjectAsset:
    return box_asset(tmp_path_factory.mktemp("cube"), (0.06, 0.06, 0.06), 0.2)


@pytest.fixture(scope="module")
def tall_box(tmp_path_factory) -> ObjectAsset:
    return box_asset(tmp_path_factory.mktemp("tall"), WRAP_EXTENTS, 0.2)


def test_params_read_the_lift_config():
    cfg = LiftConfig(hand_friction=1.3, fingertip_force=2.5, hold_object_while_closing=False,
                     object=ObjectBodyConfig(lateral_friction=0.6))
    p = MujocoLiftParams.from_config(cfg)
    assert (p.hand_friction, p.fingertip_force, p.object_friction) == (1.3, 2.5, 0.6)
    assert p.hold_object_while_closing is False and p.release_time == cfg.release_time
    assert MujocoLiftParams.from_config(cfg, timestep=0.0005).timestep == 0.0005
    with pytest.raises(InputError):
        MujocoLiftParams.from_config(cfg, no_such_setting=1.0)


def test_contact_pairs_multiply_the_frictions_like_pybullet(cube):
    cfg = LiftConfig(hand_friction=1.5, ground_friction=0.7, object=ObjectBodyConfig(lateral_friction=0.4))
    m, layout = build_model(cube, facing_palms(0.03, -0.01), MujocoLiftParams.from_config(cfg), 0.03)
    hand = {int(g) for h in layout.hands for g in h.geoms}
    obj, ground = {int(g) for g in layout.object_geoms}, layout.ground_geom
    kinds = {}
    for g1, g2, mu in zip(m.pair_geom1, m.pair_geom2, m.pair_friction[:, 0]):
        key = tuple(sorted("hand" if g in hand else "object" if g in obj else "ground" if g == ground else "?"
                           for g in (int(g1), int(g2))))
        kinds.setdefault(key, set()).add(round(float(mu), 9))
    assert kinds == {("hand", "object"): {0.6}, ("ground", "hand"): {1.05}, ("ground", "object"): {0.28},
                     ("hand", "hand"): {2.25}}
    assert not np.any(m.geom_contype) and not np.any(m.geom_conaffinity)     # nothing collides but the pairs


def test_hand_joints_have_the_model_limits_and_grip_torques(cube):
    cfg = LiftConfig(fingertip_force=3.0, abduction_share=0.4, arm_force=80.0)
    m, layout = build_model(cube, facing_palms(0.03, -0.01), MujocoLiftParams.from_config(cfg), 0.03)
    for h in layout.hands:
        model = build_hand(h.side)
        torque = grip_limits(model, 3.0, 0.4).torque
        jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in hand_joint_names(h.side)]
        assert len(jid) == 20 and min(jid) >= 0
        assert np.all(m.jnt_type[jid] == mujoco.mjtJoint.mjJNT_HINGE)
        np.testing.assert_allclose(m.jnt_range[jid], np.stack([model.lower, model.upper], 1), atol=1e-9)
        assert len(h.finger_act) == 20
        np.testing.assert_array_equal(m.actuator_trnid[h.finger_act, 0], jid)
        np.testing.assert_allclose(m.actuator_forcerange[h.finger_act], np.stack([-torque, torque], 1), rtol=1e-8)
        np.testing.assert_allclose(m.actuator_forcerange[h.base_act], [[-80.0, 80.0]] * 6)


@pytest.mark.parametrize("side", ["right", "left"])
def test_mjcf_hand_has_the_model_kinematics(cube, side):
    """MuJoCo's link frames equal the hand model's FK for a random pose and random joint angles."""
    rng = np.random.default_rng(3)
    model = build_hand(side)
    q = rng.uniform(model.lower, model.upper)
    quat = Rotation.random(random_state=4).as_quat()
    pos = np.array([0.2, -0.1, 0.3])
    params = MujocoLiftParams.from_config(LiftConfig())
    m, layout = build_model(cube, [HandGrasp(side, pos, quat, q)], params, 0.03)
    d = mujoco.MjData(m)
    d.qpos[layout.hands[0].finger_qpos] = q
    mujoco.mj_forward(m, d)
    hand = TorchHand(model, dtype=torch.float64)
    frames = hand.fk(torch.tensor(pos[None] + [0.0, 0.0, 0.03]),
                     torch.tensor(Rotation.from_quat(quat).as_matrix()[None]), torch.tensor(q[None]))[0].numpy()
    for i, name in enumerate(hand.link_names):
        b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
        np.testing.assert_allclose(d.xpos[b], frames[i, :3, 3], atol=1e-9)
        np.testing.assert_allclose(d.xmat[b].reshape(3, 3), frames[i, :3, :3], atol=1e-9)


def test_palm_deep_inside_is_infeasible(tmp_path):
    mesh = tmp_path / "cube.obj"
    trimesh.creation.box(extents=(0.06, 0.06, 0.06)).export(mesh)
    asset = prepare_object(mesh, ObjectBodyConfig(cache_dir=str(tmp_path / "c")), mass=0.2)   # VHACD hull
    half_y = asset.z_min * -1.0            # the hull's half width (VHACD's voxels inflate it a little)
    r = mujoco_lift_test(asset, facing_palms(half_y, 0.008), LiftConfig(), shift_z=-asset.z_min)
    assert r.outcome == "infeasible" and not r.success and r.n_steps == 0
    assert r.start_penetration == pytest.approx(0.008, abs=2e-4)


def test_palm_barely_inside_is_simulated(cube):
    cfg = LiftConfig()
    r = mujoco_lift_test(cube, facing_palms(0.03, 0.001), cfg, shift_z=0.03)
    assert r.start_penetration == pytest.approx(0.001, abs=2e-5)
    assert r.start_penetration < cfg.max_start_penetration
    assert r.outcome != "infeasible" and r.n_steps > 0


def test_hands_far_away_leave_the_object_on_the_ground(cube):
    grasps = facing_palms(0.03, -0.3, z=0.1)
    r = mujoco_lift_test(cube, grasps, LiftConfig(), shift_z=0.03)
    assert r.outcome == "dropped" and r.dropped and not r.success
    assert abs(r.rise) < 1e-3 and r.tilt_deg < 0.5
    assert r.start_penetration == 0.0 and r.grip_peak_over_weight == 0.0


def test_fingers_wrapped_around_a_box_lift_it(tall_box):
    cfg = LiftConfig()
    r = mujoco_lift_test(tall_box, wrapping_grasps(), cfg, shift_z=WRAP_EXTENTS[2] / 2)
    assert r.start_penetration < 5e-4
    assert r.outcome == "lifted" and r.success and not r.dropped, r.to_dict()
    assert r.rise == pytest.approx(cfg.lift_height, abs=0.005)
    assert r.tilt_deg < 5.0
    # vertical faces: friction carries the weight only if the normal grip is at least weight / mu
    assert r.grip_hold_over_weight >= 1.0 / (cfg.hand_friction * cfg.object.lateral_friction)
    assert r.grip_peak_over_weight >= r.grip_hold_over_weight


@pytest.mark.parametrize("change", [{"fingertip_force": 0.05}, {"hand_friction": 0.1, "fingertip_force": 4.0}])
def test_weak_or_slippery_fingers_drop_the_box(tall_box, change):
    """The same grasp with a tiny grip, or a 4 N grip at a hand friction of 0.1 (PyBullet's product 0.08; MuJoCo's
    default max-combination would have kept 0.8, and the box would have been lifted)."""
    r = mujoco_lift_test(tall_box, wrapping_grasps(), LiftConfig(**change), shift_z=WRAP_EXTENTS[2] / 2)
    assert r.outcome == "dropped" and not r.success
    assert r.rise < 0.01


def test_missing_hull_file_is_an_input_error(cube, tmp_path):
    asset = replace(cube, hull_paths=[tmp_path / "nope.obj"])
    with pytest.raises(InputError, match="nope.obj"):
        mujoco_lift_test(asset, facing_palms(0.03, -0.01), LiftConfig(), shift_z=0.03)


def test_two_grasps_of_one_side_are_an_input_error(cube):
    g = facing_palms(0.03, -0.01)
    with pytest.raises(InputError):
        mujoco_lift_test(cube, [g[0], g[0]], LiftConfig(), shift_z=0.03)
