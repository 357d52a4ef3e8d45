"""Loading, validation and repair of user meshes: known answers on tiny hand-made files."""
from __future__ import annotations

import logging
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
import trimesh

from bigrasp.errors import InputError
from bigrasp.objects.mesh_io import count_faces_cheaply, load_mesh
from bigrasp.objects.repair import repair_mesh
from bigrasp.objects.sampling import sample_surface
from tests.conftest import write_ycb_objs



def _ycb_objs(folder: Path) -> list[Path]:
    """The vendored YCB scans written back as OBJ files, unrepaired, as a user would bring them."""
    return write_ycb_objs(folder)


def _box(extents=(0.1, 0.2, 0.3), at=(0.0, 0.0, 0.0)) -> trimesh.Trimesh:
    box = trimesh.creation.box(extents)
    box.apply_translation(at)
    return box


def _write(path, text: str):
    path.write_text(text)
    return path


def _write_bytes(path, data: bytes):
    path.write_bytes(data)
    return path


def _mkdir(path):
    path.mkdir()
    return path


BAD_FILES = {
    "missing": (lambda d: d / "nope.obj", "file not found"),
    "directory": (lambda d: _mkdir(d / "dir.obj"), "is a directory"),
    "empty": (lambda d: _write(d / "e.stl", ""), "empty file"),
    "unknown_ext": (lambda d: _write(d / "m.xyz", "1 2 3\n"), "unsupported file type"),
    "junk_text": (lambda d: _write(d / "j.obj", "hello\nnot a mesh\n"), "not a mesh"),
    "junk_binary_stl": (lambda d: _write_bytes(d / "j.stl", bytes(range(256)) * 7),
                        "not a"),
    "junk_binary_ply": (lambda d: _write_bytes(d / "j.ply", b"\x00\x01garbage" * 50),
                        "not a readable mesh"),
    "point_cloud_ply": (lambda d: _write(d / "pc.ply", (
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
        "property float z\nend_header\n0 0 0\n1 0 0\n0 1 0\n")), "no faces"),
    "point_cloud_obj": (lambda d: _write(d / "pc.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n"), "no faces"),
    "degenerate": (lambda d: _write(d / "dg.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n"),
                   "degenerate"),
    "nan": (lambda d: _write(d / "nan.obj", "v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n"), "NaN"),
    "inf": (lambda d: _write(d / "inf.obj", "v 0 0 0\nv 1 0 0\nv 0 inf 0\nf 1 2 3\n"), "infinite"),
    "too_small": (lambda d: _write(d / "s.obj", "v 0 0 0\nv 0.0005 0 0\nv 0 0.0005 0\nf 1 2 3\n"),
                  "below 1 mm"),
    "too_large": (lambda d: _write(d / "l.obj", "v 0 0 0\nv 20000 0 0\nv 0 20000 0\nf 1 2 3\n"),
                  "above 10 m"),
    # two slivers (heights 1e-12 m): nonzero area, but repair drops both as degenerate
    "only_slivers": (lambda d: _write(d / "sliver.obj", "v 0 0 0\nv 0.1 0 0\nv 0.05 1e-12 0\nv 0 0 0.1\n"
                                                          "v 0.1 0 0.1\nv 0.05 1e-12 0.1\nf 1 2 3\nf 4 5 6\n"),
                     "no usable faces"),
    # the header claims a million faces and nothing follows: the cheap count must fire first
    "too_many_faces": (lambda d: _write(d / "big.ply", (
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
        "property float z\nelement face 1000000\nproperty list uchar int vertex_indices\n"
        "end_header\n")), "too many faces"),
}


@pytest.mark.parametrize("kind", sorted(BAD_FILES))
def test_bad_inputs_raise_input_error_with_reason(tmp_path, kind):
    make, reason = BAD_FILES[kind]
    path = make(tmp_path)
    with pytest.raises(InputError) as info:
        load_mesh(path, max_faces=1000)
    assert reason in info.value.reason
    assert str(info.value).startswith(str(path))


def test_max_faces_after_parse(tmp_path):
    path = tmp_path / "box.stl"
    _box().export(path)
    assert count_faces_cheaply(path) == 12
    with pytest.raises(InputError, match="too many faces"):
        load_mesh(path, max_faces=11)


@pytest.mark.parametrize("suffix", [".obj", ".stl", ".ply", ".glb", ".off"])
def test_each_format_round_trips_a_box(tmp_path, suffix):
    box = _box(at=(0.01, 0.02, 0.03))
    path = tmp_path / f"box{suffix}"
    box.export(path)
    loaded = load_mesh(path)
    assert loaded.units_detected == "m"
    assert loaded.mesh.is_watertight
    assert loaded.mesh.volume == pytest.approx(0.1 * 0.2 * 0.3, rel=1e-6)
    assert np.allclose(loaded.mesh.bounds, box.bounds, atol=1e-6)
    assert count_faces_cheaply(path) == 12


def test_scene_glb_and_multi_object_obj_are_concatenated(tmp_path):
    scene = trimesh.Scene([_box(at=(0, 0, 0)), _box(at=(0.5, 0, 0))])
    scene.export(tmp_path / "two.glb")
    obj = []
    for k, box in enumerate([_box(), _box(at=(0.5, 0, 0))]):
        obj.append(f"o part{k}")
        obj += [f"v {x} {y} {z}" for x, y, z in box.vertices]
        obj += [f"f {a + 1 + 8 * k} {b + 1 + 8 * k} {c + 1 + 8 * k}" for a, b, c in box.faces]
    _write(tmp_path / "two.obj", "\n".join(obj) + "\n")
    for name in ("two.glb", "two.obj"):
        loaded = load_mesh(tmp_path / name)
        assert len(loaded.mesh.faces) == 24
        assert loaded.repair.components_kept == 2
        assert loaded.mesh.volume == pytest.approx(2 * 0.006, rel=1e-6)
    assert any("concatenated 2" in n for n in load_mesh(tmp_path / "two.glb").notes)


def test_obj_with_missing_textures_loads_quietly(tmp_path, caplog):
    box = _box()
    lines = ["mtllib textured.mtl", "usemtl material_0"]
    lines += [f"v {x} {y} {z}" for x, y, z in box.vertices]
    lines += ["vt 0 0", "vt 1 0", "vt 0 1"]
    lines += [f"f {a + 1}/1 {b + 1}/2 {c + 1}/3" for a, b, c in box.faces]
    path = _write(tmp_path / "tex.obj", "\n".join(lines) + "\n")
    with warnings.catch_warnings(record=True) as caught, caplog.at_level(logging.DEBUG):
        warnings.simplefilter("always")
        loaded = load_mesh(path)
    assert loaded.mesh.is_watertight and len(loaded.mesh.faces) == 12
    assert not caught
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING]


def test_millimetres_are_detected_and_given(tmp_path):
    path = tmp_path / "mm.stl"
    _box((100.0, 200.0, 300.0)).export(path)
    auto = load_mesh(path)
    assert auto.units_detected == "mm"
    assert np.allclose(auto.mesh.extents, [0.1, 0.2, 0.3])
    assert any("millimetres" in n for n in auto.notes)
    small = tmp_path / "small.stl"
    _box((4.0, 2.0, 1.0)).export(small)  # extent 4 <= 5: metres unless told otherwise
    assert load_mesh(small).units_detected == "m"
    given = load_mesh(small, units="mm")
    assert given.units_detected == "mm" and np.allclose(given.mesh.extents, [0.004, 0.002, 0.001])


def test_y_up_is_rotated_to_z_up(tmp_path):
    cone = trimesh.creation.cone(radius=0.05, height=0.2)  # apex at +z
    y_up = cone.copy()
    y_up.vertices = cone.vertices[:, [0, 2, 1]] * [1, 1, -1]  # apex along +y, handedness kept
    path = tmp_path / "cone.ply"
    y_up.export(path)
    loaded = load_mesh(path, up="y")
    assert np.allclose(loaded.mesh.extents, cone.extents, atol=1e-6)
    apex = loaded.mesh.vertices[np.argmax(np.linalg.norm(loaded.mesh.vertices, axis=1))]
    assert np.allclose(apex, [0, 0, 0.2], atol=1e-6)
    assert loaded.mesh.volume > 0
    assert any("y-up" in n for n in loaded.notes)


def test_repair_merges_seams_drops_specks_bad_faces_and_fixes_orientation():
    box = _box()
    tri = box.triangles.reshape(-1, 3)  # every face with its own vertices: UV-seam style
    faces = np.arange(len(tri)).reshape(-1, 3)[:, ::-1]  # and inverted
    speck = _box((0.001, 0.001, 0.001), at=(1.0, 0.0, 0.0))  # 0.01 % of the area
    verts = np.vstack([tri, speck.vertices, [[0, 0, 0], [0.01, 0, 0], [0.02, 0, 0]]])
    faces = np.vstack([faces, speck.faces + len(tri), [[len(tri) + 8, len(tri) + 9, len(tri) + 10]],
                       faces[:1]])  # + a degenerate face and a duplicate face
    res = repair_mesh(trimesh.Trimesh(verts, faces, process=False))
    assert len(res.mesh.faces) == 12 and len(res.mesh.vertices) == 8
    assert res.mesh.is_watertight and res.mesh.volume == pytest.approx(0.006)
    assert res.components_kept == 1
    assert np.all(res.face_map[:12] < 12)  # the kept faces are the box's own
    text = " ".join(res.notes)
    for word in ("merged", "degenerate", "duplicate", "loose", "re-oriented"):
        assert word in text


def test_repair_fills_a_small_hole_and_keeps_a_second_real_body():
    box = _box()
    box.update_faces(np.arange(12) != 3)
    other = _box((0.05, 0.05, 0.05), at=(0.5, 0, 0))  # ~19 % of the box's area: a real part
    res = repair_mesh(trimesh.util.concatenate([box, other]))
    assert res.mesh.is_watertight
    assert res.components_kept == 2
    assert (res.face_map == -1).sum() == 1
    assert res.mesh.volume == pytest.approx(0.006 + 0.05**3, rel=1e-6)


def test_all_ycb_scans_load_repair_and_sample(tmp_path):
    ycb = _ycb_objs(tmp_path)
    assert len(ycb) == 11
    start = time.perf_counter()
    for path in ycb:
        loaded = load_mesh(path)
        assert loaded.units_detected == "m"
        assert 0.01 < loaded.mesh.extents.max() < 0.5
        assert loaded.mesh.is_watertight and loaded.mesh.volume > 0
        sample = sample_surface(loaded.mesh, 5000, seed=0)
        assert sample.points.shape == (5000, 3)
        assert np.allclose(np.linalg.norm(sample.normals, axis=1), 1.0)
    assert time.perf_counter() - start > 0  # the time is reported, never asserted


def test_repair_orients_an_open_scan_outward():
    sphere = trimesh.creation.icosphere(3)
    scan = sphere.copy()
    scan.update_faces(sphere.triangles_center[:, 2] > -0.6)  # the bottom was never scanned
    scan.invert()
    flipped = scan.faces.copy()
    flipped[::3] = flipped[::3, ::-1]  # and a third of the faces wound the other way
    res = repair_mesh(trimesh.Trimesh(scan.vertices, flipped, process=False))
    assert not res.mesh.is_watertight  # the opening is too large to fill
    outward = np.einsum("ij,ij->i", res.mesh.face_normals, res.mesh.triangles_center)
    assert np.all(outward > 0)


def test_an_unused_nan_vertex_is_harmless(tmp_path):
    box = _box()
    lines = [f"v {x} {y} {z}" for x, y, z in box.vertices] + ["v nan nan nan"]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in box.faces]
    loaded = load_mesh(_write(tmp_path / "stray.obj", "\n".join(lines) + "\n"))
    assert len(loaded.mesh.vertices) == 8 and loaded.mesh.is_watertight


def test_a_far_loose_speck_decides_neither_the_units_nor_the_scale(tmp_path):
    """A 20 cm box with a 1 mm speck 8 m away: read in metres (the speck made it look like mm, and
    the box came out 0.2 mm across), and repair then drops the speck."""
    import trimesh
    from bigrasp.objects.mesh_io import body_extent

    box = trimesh.creation.box(extents=(0.2, 0.1, 0.1))
    speck = trimesh.creation.box(extents=(0.001, 0.001, 0.001))
    speck.apply_translation([8.0, 0.0, 0.0])
    path = tmp_path / "box_and_speck.obj"
    trimesh.util.concatenate([box, speck]).export(path)
    assert body_extent(trimesh.load(path, force="mesh")) == pytest.approx(0.2, abs=1e-6)
    loaded = load_mesh(path)
    assert loaded.units_detected == "m"
    assert loaded.mesh.extents.max() == pytest.approx(0.2, abs=1e-6)       # the speck was dropped


def test_a_glb_read_z_up_warns_that_gltf_is_y_up(tmp_path, caplog):
    box = trimesh.creation.box(extents=(0.1, 0.2, 0.3))
    path = tmp_path / "box.glb"
    box.export(path)
    with caplog.at_level(logging.WARNING, logger="bigrasp.objects.mesh_io"):
        load_mesh(path)
    assert any("y-up by its specification" in r.getMessage() for r in caplog.records)
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="bigrasp.objects.mesh_io"):
        load_mesh(path, up="y")
    assert not any("y-up" in r.getMessage() for r in caplog.records)
