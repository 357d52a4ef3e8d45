"""PyBullet lift test with a two-paddle test gripper (the real hand is tested in test_sim_hand.py)."""
import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from bigrasp.errors import InputError
from bigrasp.grasp.types import HandGrasp
from bigrasp.sim.lift import LiftConfig, lift_test
from bigrasp.sim.object_body import ObjectBodyConfig

# A minimal test 'hand': a palm block with one prismatic paddle along local +z; joint 0 extends
# the paddle, whose face towards the object is at local z = FACE_OFFSET + q.

PADDLE_URDF = """<?xml version="1.0"?>
<robot name="paddle_{side}">
  <link name="palm">
    <inertial><origin xyz="0 0 0"/><mass value="0.1"/><inertia ixx="1e-5" iyy="1e-5" izz="1e-5" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><box size="0.02 0.02 0.02"/></geometry></visual>
    <collision><geometry><box size="0.02 0.02 0.02"/></geometry></collision>
  </link>
  <link name="paddle">
    <inertial><origin xyz="0 0 0.005"/><mass value="0.05"/><inertia ixx="1e-5" iyy="1e-5" izz="1e-5" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.005"/><geometry><box size="0.06 0.06 0.01"/></geometry></visual>
    <collision><origin xyz="0 0 0.005"/><geometry><box size="0.06 0.06 0.01"/></geometry></collision>
  </link>
  <joint name="extend" type="prismatic">
    <parent link="palm"/><child link="paddle"/><origin xyz="0 0 0.01"/><axis xyz="0 0 1"/>
    <limit lower="0" upper="0.1" effort="100" velocity="1"/>
  </joint>
</robot>
"""
FACE_OFFSET = 0.02


def write_paddle_urdfs(folder: Path) -> dict[str, Path]:
    out = {}
    for side in ("right", "left"):
        out[side] = folder / f"paddle_{side}.urdf"
        out[side].write_text(PADDLE_URDF.format(side=side))
    return out


def write_box(path: Path, extents=(0.1, 0.1, 0.1)) -> Path:
    trimesh.creation.box(extents=extents).export(path)   # centred at the origin
    return path


def paddle_grasp(side: str, face_point, inward, stand_off=0.02) -> HandGrasp:
    """Palm ``FACE_OFFSET + 0.02`` behind ``face_point`` along -``inward`` and the paddle at
    q = ``stand_off``: its face touches ``face_point`` at 0.02, and is ``stand_off - 0.02`` inside beyond."""
    d = np.asarray(inward, dtype=float) / np.linalg.norm(inward)
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, d)
    s = np.linalg.norm(axis)
    angle = np.arctan2(s, d @ z)
    axis = axis / s if s > 1e-9 else np.array([1.0, 0.0, 0.0])
    quat = np.concatenate([axis * np.sin(angle / 2), [np.cos(angle / 2)]])
    pos = np.asarray(face_point, dtype=float) - d * (FACE_OFFSET + 0.02)
    return HandGrasp(side, pos, quat, np.array([stand_off]),
                     contact_points=np.asarray(face_point, dtype=float)[None], contact_normals=d[None])


@pytest.fixture(scope="module")
def scene_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("sim")
    return d, write_paddle_urdfs(d), write_box(d / "box.obj")


MU_HAND, MU_OBJECT = 1.0, 0.5      # PyBullet multiplies the two: mu = 0.5


def _cfg(folder, **kw):
    obj = ObjectBodyConfig(cache_dir=str(folder / "cache"), lateral_friction=MU_OBJECT)
    return LiftConfig(hand_friction=MU_HAND, **{"fingertip_force": 30.0, "object": obj, **kw})


def _clamp(depth: float = 0.0):
    """Two paddles on the box's +-x faces; ``depth`` m already inside at the start."""
    return [paddle_grasp("right", [0.05, 0, 0], [-1, 0, 0], stand_off=0.02 + depth),
            paddle_grasp("left", [-0.05, 0, 0], [1, 0, 0], stand_off=0.02 + depth)]


def test_two_paddle_squeeze_lifts_box_with_sound_physics(scene_files):
    """Two pads pressing 30 N each on a 0.3 kg box: lifted, no slip at the release, the holding grip
    is the two pads' force (60 N = 20 x the weight) and the disturbance test holds."""
    folder, urdfs, box = scene_files
    res = lift_test(box, _clamp(), urdfs, _cfg(folder, push_test=True), mass=0.3, render_path=folder / "lift.png")
    assert res.success and res.outcome == "lifted" and not res.dropped
    assert res.lift_height == pytest.approx(0.15, abs=0.01)
    assert res.tilt_deg < 2.0 and abs(res.yaw_deg) < 2.0
    assert res.start_penetration <= 0.002
    assert res.grip_hold_over_weight == pytest.approx(60.0 / (0.3 * 9.81), rel=0.2)
    assert res.grip_peak_over_weight >= res.grip_hold_over_weight
    assert res.release_slip < 0.001 and res.release_turn_deg < 2.0
    assert res.n_contacts["right"] > 0 and res.n_contacts["left"] > 0
    # the two pads are force-bounded servos, both at their bound: along their common axis the box
    # has no stiffness, so a push along +-x slides it (a known limit of force-bounded fingers)
    assert res.push is not None and all(res.push[k] for k in ("+y", "-y", "+z", "-z"))
    from PIL import Image
    with Image.open(folder / "lift.png") as im:       # the before/after strip: two pictures side by side
        px = np.asarray(im.convert("RGB"), dtype=np.int64)
    w = LiftConfig().render_size[0]
    assert px.shape[1] == 2 * w
    before, after = px[30:, :w], px[30:, w:]
    assert before.std() > 10 and after.std() > 10 and np.abs(before - after).mean() > 1.0   # the scene moved
    d = json.loads(json.dumps(res.to_dict()))        # sim.json-ready
    assert d["success"] is True and "push_ok" in d and set(d["timings"]) >= {"sim_s", "total_s"}


@pytest.mark.parametrize("factor, holds", [(1.2, True), (0.8, False)])
def test_pads_hold_a_box_iff_friction_carries_its_weight(scene_files, factor, holds):
    """Coulomb: two pads squeezing with F hold a box of mass m iff 2 mu F >= m g; 20 % on each side
    of the threshold force F* = m g / (2 mu) the test must say so."""
    folder, urdfs, box = scene_files
    mass = 1.0
    threshold = mass * 9.81 / (2 * MU_HAND * MU_OBJECT)
    res = lift_test(box, _clamp(), urdfs, _cfg(folder, fingertip_force=factor * threshold, push_test=False), mass=mass)
    assert res.success is holds, res.to_dict()
    assert res.outcome == ("lifted" if holds else "dropped")


def test_grasp_starting_5mm_deep_is_infeasible_and_not_simulated(scene_files):
    folder, urdfs, box = scene_files
    res = lift_test(box, _clamp(depth=0.005), urdfs, _cfg(folder), mass=0.3)
    assert res.outcome == "infeasible" and not res.success
    assert res.start_penetration == pytest.approx(0.005, abs=0.0015)
    assert res.n_steps == 0 and res.lift_height == 0.0


def test_swapping_the_load_order_keeps_a_stable_grasps_outcome(scene_files):
    folder, urdfs, box = scene_files
    a = lift_test(box, _clamp(), urdfs, _cfg(folder, push_test=False), mass=0.3)
    b = lift_test(box, _clamp(), urdfs, _cfg(folder, push_test=False, reverse_load_order=True), mass=0.3)
    assert a.success and b.success
    assert a.lift_height == pytest.approx(b.lift_height, abs=0.003)
    assert abs(a.tilt_deg - b.tilt_deg) < 1.0


def test_one_paddle_touch_on_heavy_box_fails(scene_files):
    folder, urdfs, box = scene_files
    res = lift_test(box, _clamp()[:1], urdfs, _cfg(folder), mass=5.0)
    assert not res.success
    assert res.lift_height < 0.05


def test_the_hands_loads_balance_the_weight_of_a_held_box_and_show_a_press_from_above(scene_files):
    """Statics: held in the air by two paddles, the hands' summed vertical force on the box is its
    weight (friction alone, the pads push sideways: no press), each paddle's normal force its 30 N
    bound; one paddle on the top face pushes the box into the ground with that bound (10 x 0.3 kg)."""
    folder, urdfs, box = scene_files
    mass, weight = 0.3, 0.3 * 9.81
    res = lift_test(box, _clamp(), urdfs, _cfg(folder, push_test=False), mass=mass)
    assert res.success
    assert res.held_support_over_weight == pytest.approx(1.0, abs=0.05)
    assert res.press_over_weight < 0.05
    held = res.link_loads["held"]
    assert set(held) == {"right", "left"} and all(set(v) == {"paddle"} for v in held.values())
    for side, sign in (("right", -1.0), ("left", 1.0)):        # each pad pushes toward the other
        fx, _, _, fn, _ = held[side]["paddle"]
        assert fn == pytest.approx(30.0, rel=0.05) and fx == pytest.approx(sign * 30.0, rel=0.05)
    top = [paddle_grasp("right", [0.0, 0.0, 0.05], [0, 0, -1])]
    res = lift_test(box, top, urdfs, _cfg(folder, push_test=False), mass=mass)
    assert not res.success
    assert res.press_over_weight == pytest.approx(30.0 / weight, rel=0.1)
    down = res.link_loads["released"]["right"]["paddle"]
    assert down[2] == pytest.approx(-30.0, rel=0.1) and down[4] == pytest.approx(30.0, rel=0.1)


def test_grasps_are_shifted_with_the_object(scene_files):
    """The same clamp on a box whose mesh frame sits 0.3 m lower still works: the object is put
    on the ground and the grasps follow."""
    folder, urdfs, _ = scene_files
    low = folder / "low_box.obj"
    trimesh.creation.box(extents=(0.1, 0.1, 0.1)).apply_translation([0, 0, -0.3]).export(low)
    grasps = [paddle_grasp("right", [0.05, 0, -0.3], [-1, 0, 0]), paddle_grasp("left", [-0.05, 0, -0.3], [1, 0, 0])]
    res = lift_test(low, grasps, urdfs, _cfg(folder, push_test=False), mass=0.3)
    assert res.success
    assert res.z_shift == pytest.approx(0.35, abs=0.005)


def test_bad_inputs(scene_files):
    folder, urdfs, box = scene_files
    with pytest.raises(InputError):
        lift_test(box, [], urdfs, _cfg(folder))
    with pytest.raises(InputError):
        lift_test(folder / "missing.obj", _clamp(), urdfs, _cfg(folder))
    g = _clamp()[0]
    g.joints = np.zeros(3)
    with pytest.raises(InputError):
        lift_test(box, [g], urdfs, _cfg(folder))


def test_invalid_settings_are_named():
    with pytest.raises(ValueError, match="arm_force"):
        LiftConfig(arm_force=0.0).validate()
    with pytest.raises(ValueError, match="max_start_penetration"):
        LiftConfig(max_start_penetration=-1.0).validate()


def test_tilt_is_the_vertical_axis_and_yaw_is_reported_apart():
    """A turn about the vertical is yaw, not tilt; a turn about a horizontal axis is tilt."""
    from scipy.spatial.transform import Rotation

    from bigrasp.sim.scene import tilt_from_vertical_deg, yaw_deg
    start = Rotation.from_euler("x", 20, degrees=True)
    turned = Rotation.from_euler("z", 40, degrees=True) * start
    assert tilt_from_vertical_deg(start.as_quat(), turned.as_quat()) == pytest.approx(0.0, abs=1e-6)
    assert yaw_deg(start.as_quat(), turned.as_quat()) == pytest.approx(40.0, abs=1e-6)
    tipped = Rotation.from_euler("y", 25, degrees=True) * start
    assert tilt_from_vertical_deg(start.as_quat(), tipped.as_quat()) == pytest.approx(25.0, abs=1e-6)


def test_stop_when_dropped_ends_a_certain_drop_early_and_changes_nothing_else(scene_files):
    """A weak squeeze leaves the heavy box on the ground: with ``stop_when_dropped`` the lift ends
    once the paddles are out of reach, with the same failure; a lift that holds is step for step
    the same with or without it."""
    folder, urdfs, box = scene_files
    weak = _cfg(folder, fingertip_force=2.0, push_test=False)
    full = lift_test(box, _clamp(), urdfs, weak, mass=5.0)
    weak.stop_when_dropped = True
    short = lift_test(box, _clamp(), urdfs, weak, mass=5.0)
    assert full.dropped and not full.stopped_early
    assert short.dropped and short.stopped_early and not short.success
    assert short.n_steps < 0.8 * full.n_steps
    assert short.lift_height == pytest.approx(full.lift_height, abs=0.005)
    held = [lift_test(box, _clamp(), urdfs, _cfg(folder, stop_when_dropped=on, push_test=False), mass=0.3)
            for on in (False, True)]
    assert held[0].success and not held[1].stopped_early
    assert held[0].n_steps == held[1].n_steps
    assert held[0].lift_height == held[1].lift_height and held[0].tilt_deg == held[1].tilt_deg
