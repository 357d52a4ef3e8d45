"""Object bodies: VHACD cache, masses, inertia, the YCB mass table."""
from pathlib import Path

import numpy as np
import pybullet as p
import pytest
import trimesh

from bigrasp.errors import InputError
from bigrasp.grasp.masses import DEFAULT_YCB_SOURCES
from bigrasp.sim.object_body import (ObjectBodyConfig, load_object, load_ycb_masses, mass_for_mesh,
                                     prepare_object)

SOURCES = Path(DEFAULT_YCB_SOURCES)


@pytest.fixture()
def box(tmp_path):
    path = tmp_path / "box.obj"
    trimesh.creation.box(extents=(0.2, 0.1, 0.05)).apply_translation([0.1, 0, 0.3]).export(path)
    return path


def test_vhacd_is_cached_by_content_and_parameters(box, tmp_path):
    cfg = ObjectBodyConfig(cache_dir=str(tmp_path / "cache"), decomposition="vhacd")
    a = prepare_object(box, cfg)
    b = prepare_object(box, cfg)
    assert a.method == "vhacd" and not a.cache_hit and b.cache_hit
    assert a.urdf_path == b.urdf_path
    cfg2 = ObjectBodyConfig(cache_dir=cfg.cache_dir, decomposition="vhacd", vhacd_resolution=20_000)
    assert not prepare_object(box, cfg2).cache_hit             # new parameters -> new entry
    copy = tmp_path / "renamed.obj"
    copy.write_bytes(box.read_bytes())
    assert prepare_object(copy, cfg).cache_hit                 # same content -> same entry


def _prepare_in_child(args):
    box, cache = args
    a = prepare_object(box, ObjectBodyConfig(cache_dir=cache))
    return a.cache_hit, [h.read_bytes() for h in a.hull_paths]


def test_two_processes_decompose_one_mesh_once(box, tmp_path):
    """Parallel workers on the same mesh: one builds the entry while the other waits for it
    (before the lock both ran VHACD into the same folder)."""
    import multiprocessing as mp
    with mp.get_context("spawn").Pool(2) as pool:
        out = pool.map(_prepare_in_child, [(box, str(tmp_path / "cache"))] * 2)
    assert sorted(hit for hit, _ in out) == [False, True]
    assert out[0][1] == out[1][1]


def test_mass_and_inertia_of_a_box(box, tmp_path):
    """Uniform density: m = rho * V; a cuboid's inertia is m (b^2 + c^2) / 12 etc."""
    cfg = ObjectBodyConfig(cache_dir=str(tmp_path / "cache"), density=500.0)
    a = prepare_object(box, cfg)
    assert a.volume == pytest.approx(0.2 * 0.1 * 0.05, rel=0.1)
    assert a.mass == pytest.approx(500.0 * a.volume)
    assert a.center_of_mass == pytest.approx([0.1, 0.0, 0.3], abs=2e-3)
    assert a.z_min == pytest.approx(0.275, abs=3e-3)
    real = prepare_object(box, cfg, mass=2.0)
    expect = 2.0 / 12 * np.array([0.1 ** 2 + 0.05 ** 2, 0.2 ** 2 + 0.05 ** 2, 0.2 ** 2 + 0.1 ** 2])
    assert np.diag(real.inertia) == pytest.approx(expect, rel=0.15)
    cid = p.connect(p.DIRECT)
    try:
        body = load_object(cid, real, cfg, [0, 0, 0])
        info = p.getDynamicsInfo(body, -1, physicsClientId=cid)
        assert info[0] == pytest.approx(2.0)
        assert sorted(info[2]) == pytest.approx(sorted(expect), rel=0.15)
        assert info[1] == pytest.approx(cfg.lateral_friction)
    finally:
        p.disconnect(cid)


def test_ycb_mass_table():
    masses = load_ycb_masses(SOURCES)
    assert masses["mug/ycb_025_mug.obj"] == pytest.approx(0.118)
    assert mass_for_mesh("/anywhere/ycb_048_hammer.obj", masses) == pytest.approx(0.665)
    assert mass_for_mesh("unknown.obj", masses) is None
    assert len({k for k in masses if k.endswith(".obj")}) == 11


def test_bad_mesh_inputs(tmp_path):
    cfg = ObjectBodyConfig(cache_dir=str(tmp_path / "cache"))
    with pytest.raises(InputError):
        prepare_object(tmp_path / "none.obj", cfg)
    with pytest.raises(InputError):
        load_ycb_masses(tmp_path / "none.md")
