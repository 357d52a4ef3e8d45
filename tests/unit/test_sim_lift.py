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
    """Palm ``FACE_OFFSET + stand_off`` behind ``face_point`` along -``inward``; the paddle face
    touches ``face_point`` at q = stand_off."""
    d = np.asarray(inward, dtype=float) / np.linalg.norm(inward)
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, d)
    s = np.linalg.norm(axis)
    angle = np.arctan2(s, d @ z)
    axis = axis / s if s > 1e-9 else np.array([1.0, 0.0, 0.0])
    quat = np.concatenate([axis * np.sin(angle / 2), [np.cos(angle / 2)]])
    pos = np.asarray(face_point, dtype=float) - d * (FACE_OFFSET + stand_off)
    return HandGrasp(side, pos, quat, np.array([stand_off]),
                     contact_points=np.asarray(face_point, dtype=float)[None], contact_normals=d[None])


@pytest.fixture(scope="module")
def scene_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("sim")
    return d, write_paddle_urdfs(d), write_box(d / "box.obj")


def _cfg(folder, **kw):
    return LiftConfig(squeeze=0.01, finger_force=30.0, object=ObjectBodyConfig(cache_dir=str(folder / "cache")), **kw)


def _clamp():
    return [paddle_grasp("right", [0.05, 0, 0], [-1, 0, 0]), paddle_grasp("left", [-0.05, 0, 0], [1, 0, 0])]


def test_two_paddle_squeeze_lifts_box(scene_files):
    folder, urdfs, box = scene_files
    res = lift_test(box, _clamp(), urdfs, _cfg(folder, push_test=True), mass=0.3, render_path=folder / "lift.png")
    assert res.success and not res.dropped
    assert res.lift_height == pytest.approx(0.15, abs=0.01)
    assert res.tilt_deg < 2.0
    assert res.n_contacts["right"] > 0 and res.n_contacts["left"] > 0
    assert res.push is not None and all(res.push.values())
    assert (folder / "lift.png").stat().st_size > 1000
    d = json.loads(json.dumps(res.to_dict()))        # sim.json-ready
    assert d["success"] is True and set(d["timings"]) >= {"sim_s", "total_s"}


def test_one_paddle_touch_on_heavy_box_fails(scene_files):
    folder, urdfs, box = scene_files
    res = lift_test(box, _clamp()[:1], urdfs, _cfg(folder), mass=5.0)
    assert not res.success
    assert res.lift_height < 0.05


def test_weak_squeeze_drops_heavy_box(scene_files):
    """2 * mu * F = 2 * (1.2 * 0.8) * 2 N < 5 kg * 9.81: friction cannot carry the weight."""
    folder, urdfs, box = scene_files
    cfg = _cfg(folder)
    cfg.finger_force = 2.0
    res = lift_test(box, _clamp(), urdfs, cfg, mass=5.0)
    assert not res.success


def test_grasps_are_shifted_with_the_object(scene_files):
    """The same clamp on a box whose mesh frame sits 0.3 m lower still works: the object is put
    on the ground and the grasps follow."""
    folder, urdfs, _ = scene_files
    low = folder / "low_box.obj"
    trimesh.creation.box(extents=(0.1, 0.1, 0.1)).apply_translation([0, 0, -0.3]).export(low)
    grasps = [paddle_grasp("right", [0.05, 0, -0.3], [-1, 0, 0]), paddle_grasp("left", [-0.05, 0, -0.3], [1, 0, 0])]
    res = lift_test(low, grasps, urdfs, _cfg(folder), mass=0.3)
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


def test_stop_when_dropped_ends_a_certain_drop_early_and_changes_nothing_else(scene_files):
    """A weak squeeze leaves the heavy box on the ground: with ``stop_when_dropped`` the lift ends
    once the paddles are out of reach, with the same failure; a lift that holds is step for step
    the same with or without it."""
    folder, urdfs, box = scene_files
    weak = _cfg(folder)
    weak.finger_force = 2.0
    full = lift_test(box, _clamp(), urdfs, weak, mass=5.0)
    weak.stop_when_dropped = True
    short = lift_test(box, _clamp(), urdfs, weak, mass=5.0)
    assert full.dropped and not full.stopped_early
    assert short.dropped and short.stopped_early and not short.success
    assert short.n_steps < 0.8 * full.n_steps
    assert short.lift_height == pytest.approx(full.lift_height, abs=0.005)
    held = [lift_test(box, _clamp(), urdfs, _cfg(folder, stop_when_dropped=on), mass=0.3) for on in (False, True)]
    assert held[0].success and not held[1].stopped_early
    assert held[0].n_steps == held[1].n_steps
    assert held[0].lift_height == held[1].lift_height and held[0].tilt_deg == held[1].tilt_deg
