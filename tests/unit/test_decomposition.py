"""Convex decompositions of the object body: holes stay open, volumes, cache keys, config checks."""
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")   # CoACD's OpenMP threads, before it is first loaded

import logging
from pathlib import Path

import numpy as np
import pytest
import trimesh

from bigrasp.sim import object_body
from bigrasp.sim.object_body import ObjectBodyConfig, prepare_object


def _hulls(asset) -> list[trimesh.Trimesh]:
    return [trimesh.load(h, force="mesh") for h in asset.hull_paths]


def _inside_any(points, hulls, tol=1e-6) -> np.ndarray:
    points = np.atleast_2d(points)
    inside = np.zeros(len(points), bool)
    for h in hulls:
        hull = h.convex_hull
        off = np.einsum("ij,ij->i", hull.face_normals, hull.triangles[:, 0])
        inside |= (points @ hull.face_normals.T - off <= tol).all(axis=1)
    return inside


def _union_volume(hulls) -> float:
    import manifold3d as mf
    parts = [mf.Manifold(mf.Mesh(vert_properties=np.asarray(h.vertices, np.float32),
                                 tri_verts=np.asarray(h.faces, np.uint32))) for h in hulls]
    return mf.Manifold.batch_boolean(parts, mf.OpType.Add).volume()


def _write(mesh: trimesh.Trimesh, path: Path) -> Path:
    mesh.export(path)
    return path


@pytest.fixture()
def cache(tmp_path):
    return str(tmp_path / "cache")


def test_torus_hole_stays_open_under_the_default(tmp_path, cache):
    """A 4 cm ring of 8 mm tube radius (a mug handle's proportions): the centre of the hole is outside
    every hull, while points on the tube's centre line are inside one."""
    torus = _write(trimesh.creation.torus(0.04, 0.008, major_sections=48, minor_sections=16), tmp_path / "torus.obj")
    asset = prepare_object(torus, ObjectBodyConfig(cache_dir=cache))
    assert asset.method == ObjectBodyConfig().decomposition
    hulls = _hulls(asset)
    assert not _inside_any([0.0, 0.0, 0.0], hulls).any()
    assert not _inside_any([[0.02, 0.0, 0.0], [0.0, -0.02, 0.0]], hulls).any()   # halfway to the tube
    ring = 0.04 * np.stack([np.cos(a := np.linspace(0, 2 * np.pi, 12, endpoint=False)), np.sin(a),
                            np.zeros_like(a)], 1)
    assert _inside_any(ring, hulls).all()


def test_mug_handle_loop_stays_open(tmp_path, cache):
    """A solid 8 cm cup with a ring handle (5 mm tube, 3.6 cm loop) fused to its side: the free part of
    the loop is outside every hull (VHACD at 50k voxels fills it), and the hulls add < 3 % volume."""
    body = trimesh.creation.cylinder(radius=0.04, height=0.1, sections=48).apply_translation([0, 0, 0.05])
    ring = trimesh.creation.torus(0.018, 0.005, major_sections=40, minor_sections=12)
    ring.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    mug = trimesh.boolean.union([body, ring.apply_translation([0.053, 0, 0.05])], engine="manifold")
    hulls = _hulls(prepare_object(_write(mug, tmp_path / "mug.obj"), ObjectBodyConfig(cache_dir=cache)))
    loop = [[0.053, 0, 0.05], [0.047, 0, 0.05], [0.06, 0, 0.05], [0.053, 0, 0.058], [0.053, 0, 0.042]]
    assert not _inside_any(loop, hulls).any()
    assert _inside_any([[0.053, 0, 0.068], [0.071, 0, 0.05], [0, 0, 0.05]], hulls).all()   # handle, body
    assert _union_volume(hulls) == pytest.approx(mug.volume, rel=0.03)


def test_thin_walled_cup_stays_hollow(tmp_path, cache):
    """A 4 mm wall around a 6 cm bore (a mug's wall): the axis of the bore is outside every hull and
    the collision shape adds little volume to the wall."""
    tube = trimesh.creation.annulus(r_min=0.03, r_max=0.034, height=0.08, sections=64)
    path = _write(tube, tmp_path / "tube.obj")
    hulls = _hulls(prepare_object(path, ObjectBodyConfig(cache_dir=cache)))
    axis = np.stack([np.zeros(9), np.zeros(9), np.linspace(-0.035, 0.035, 9)], 1)
    assert not _inside_any(axis, hulls).any()
    assert not _inside_any([[0.025, 0, 0], [0, 0.025, 0.02]], hulls).any()     # 5 mm in from the wall
    assert _union_volume(hulls) == pytest.approx(tube.volume, rel=0.25)


@pytest.mark.parametrize("method,rel", [("coacd", 0.03), ("vhacd", 0.2)])
def test_box_decomposition_keeps_the_box_volume(tmp_path, cache, method, rel):
    """CoACD cuts the surface and keeps a box; VHACD voxelises it and inflates it (+15 % at its
    library default of 50k voxels)."""
    box = _write(trimesh.creation.box(extents=(0.2, 0.1, 0.05)), tmp_path / "box.obj")
    asset = prepare_object(box, ObjectBodyConfig(cache_dir=cache, decomposition=method))
    assert asset.method == method
    assert _union_volume(_hulls(asset)) == pytest.approx(0.2 * 0.1 * 0.05, rel=rel)


def test_cache_key_and_entry_differ_between_methods(tmp_path, cache):
    v, c = ObjectBodyConfig(decomposition="vhacd"), ObjectBodyConfig(decomposition="coacd")
    assert v.decomposition_key()["method"] == "vhacd" and c.decomposition_key()["method"] == "coacd"
    assert v.decomposition_key() != c.decomposition_key()
    # a method's key ignores the other method's parameters, and follows its own
    assert ObjectBodyConfig(decomposition="coacd", vhacd_resolution=1000).decomposition_key() == c.decomposition_key()
    assert ObjectBodyConfig(decomposition="coacd", coacd_threshold=0.02).decomposition_key() != c.decomposition_key()
    assert ObjectBodyConfig(decomposition="vhacd", coacd_threshold=0.02).decomposition_key() == v.decomposition_key()
    box = _write(trimesh.creation.box(extents=(0.1, 0.05, 0.05)), tmp_path / "box.obj")
    a = prepare_object(box, ObjectBodyConfig(cache_dir=cache, decomposition="vhacd"))
    b = prepare_object(box, ObjectBodyConfig(cache_dir=cache, decomposition="coacd"))
    assert not a.cache_hit and not b.cache_hit and a.urdf_path.parent != b.urdf_path.parent
    assert (a.method, b.method) == ("vhacd", "coacd")
    assert prepare_object(box, ObjectBodyConfig(cache_dir=cache, decomposition="coacd")).cache_hit


def test_coacd_is_reproducible_with_its_seed(tmp_path):
    ell = trimesh.boolean.union([trimesh.creation.box(extents=(0.1, 0.02, 0.02)),
                                 trimesh.creation.box(extents=(0.02, 0.1, 0.02)).apply_translation([0.04, 0.04, 0])],
                                engine="manifold")
    path = _write(ell, tmp_path / "ell.obj")
    runs = [prepare_object(path, ObjectBodyConfig(cache_dir=str(tmp_path / f"c{i}"), decomposition="coacd"))
            for i in range(2)]
    assert [h.read_bytes() for h in runs[0].hull_paths] == [h.read_bytes() for h in runs[1].hull_paths]
    assert len(runs[0].hull_paths) >= 2          # an L is not convex


@pytest.mark.parametrize("field,value,match", [
    ("decomposition", "vhcad", "decomposition must be one of vhacd, coacd"),
    ("coacd_threshold", 0.0, "coacd_threshold"),
    ("coacd_max_hulls", 0, "coacd_max_hulls"),
    ("coacd_preprocess", "yes", "coacd_preprocess"),
    ("coacd_mcts_iterations", 0, "coacd_mcts_iterations"),
    ("vhacd_resolution", -5, "vhacd_resolution"),
])
def test_invalid_values_raise_where_the_config_is_read(tmp_path, cache, field, value, match):
    cfg = ObjectBodyConfig(cache_dir=cache, **{field: value})
    with pytest.raises(ValueError, match=match):
        cfg.validate()
    box = _write(trimesh.creation.box(extents=(0.1, 0.05, 0.05)), tmp_path / "box.obj")
    with pytest.raises(ValueError, match=match):         # before any decomposition runs
        prepare_object(box, cfg)
    assert not Path(cache).exists()


def test_coacd_failure_falls_back_to_vhacd(tmp_path, cache, monkeypatch, caplog):
    def broken(*_):
        raise RuntimeError("no hulls today")
    monkeypatch.setattr(object_body, "_run_coacd", broken)
    box = _write(trimesh.creation.box(extents=(0.1, 0.05, 0.05)), tmp_path / "box.obj")
    with caplog.at_level(logging.WARNING, logger="bigrasp.sim.object_body"):
        asset = prepare_object(box, ObjectBodyConfig(cache_dir=cache, decomposition="coacd"))
    assert asset.method == "vhacd" and len(asset.hull_paths) >= 1
    assert any("CoACD failed" in r.getMessage() and "no hulls today" in r.getMessage() for r in caplog.records)


def test_a_crashing_coacd_costs_only_its_decomposition(tmp_path, cache, monkeypatch, caplog):
    """CoACD's C++ can die by a segmentation fault: it runs in a child process, so the caller lives
    on and falls back to VHACD."""
    import sys
    crash = [sys.executable, "-c", "import os, signal; os.kill(os.getpid(), signal.SIGSEGV)"]
    monkeypatch.setattr(object_body, "COACD_WORKER", crash)
    box = _write(trimesh.creation.box(extents=(0.1, 0.05, 0.05)), tmp_path / "box.obj")
    with caplog.at_level(logging.WARNING, logger="bigrasp.sim.object_body"):
        asset = prepare_object(box, ObjectBodyConfig(cache_dir=cache, decomposition="coacd"))
    assert asset.method == "vhacd"
    assert any("CoACD exited with status -11" in r.getMessage() for r in caplog.records)


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGKILL"])
def test_a_coacd_child_stopped_from_outside_caches_no_fallback_shape(tmp_path, cache, monkeypatch, sig):
    """A scheduler's SIGTERM to the process group, or the OOM killer, ends the CoACD child: that is
    not the mesh's failure, so no VHACD shape is built in its place (it would stay the mesh's shape
    in the cache for every later run); the caller gets the error, and the next call decomposes."""
    import sys
    stop = [sys.executable, "-c", f"import os, signal; os.kill(os.getpid(), signal.{sig})"]
    monkeypatch.setattr(object_body, "COACD_WORKER", stop)
    box = _write(trimesh.creation.box(extents=(0.1, 0.05, 0.05)), tmp_path / "box.obj")
    cfg = ObjectBodyConfig(cache_dir=cache, decomposition="coacd")
    with pytest.raises(object_body.DecompositionStopped, match="stopped by signal"):
        prepare_object(box, cfg)
    assert not list(Path(cache).rglob("meta.json"))                 # nothing cached
    crash = [sys.executable, "-c", "import os, signal; os.kill(os.getpid(), signal.SIGSEGV)"]
    monkeypatch.setattr(object_body, "COACD_WORKER", crash)        # the next call decomposes (a crash: VHACD)
    assert prepare_object(box, cfg).method == "vhacd"
