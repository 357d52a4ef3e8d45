"""The interactive 3D view of grasp scenes (``bigrasp.reporting.scene_view``)."""
import json
import re

import numpy as np
import pytest
import trimesh
from PIL import Image

from bigrasp.errors import InputError
from bigrasp.reporting.scene_view import cluster_vertices, scene_payload, write_scene_viewer
from tests.unit.test_reporting_html import _console_lines, _render

ORANGE = (235, 125, 40, 255)


def _glb(path, n_sub: int = 2):
    scene = trimesh.Scene()
    box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    box.visual.face_colors = (190, 190, 190, 255)
    scene.add_geometry(box, geom_name="object")
    ball = trimesh.creation.icosphere(subdivisions=n_sub, radius=0.03)
    ball.apply_translation((0.08, 0.0, 0.0))
    ball.visual.face_colors = ORANGE
    scene.add_geometry(ball, geom_name="right_hand")
    path.write_bytes(scene.export(file_type="glb"))
    return path


def test_payload_keeps_every_mesh_its_colour_and_the_scene_centred(tmp_path):
    data = scene_payload(_glb(tmp_path / "s.glb"))
    assert sorted(m["c"] for m in data["meshes"]) == [[190, 190, 190], [235, 125, 40]]
    v = np.concatenate([np.reshape(m["v"], (-1, 3)) for m in data["meshes"]])
    lo, hi = v.min(0), v.max(0)
    assert np.abs(lo + hi).max() <= 2                   # centred on the bounding box (rounding aside)
    assert data["radius"] == pytest.approx(np.linalg.norm(v, axis=1).max(), rel=1e-3)
    box = next(m for m in data["meshes"] if m["c"] == [190, 190, 190])
    assert len(box["f"]) == 12 * 3 and max(box["f"]) < len(box["v"]) // 3


def test_clustering_thins_a_dense_mesh_and_keeps_its_extent():
    sphere = trimesh.creation.icosphere(subdivisions=6, radius=0.05)      # 81 920 faces
    v, f = cluster_vertices(sphere.vertices, sphere.faces, 5000)
    assert len(f) <= 5000 and len(f) > 500
    assert np.ptp(v, axis=0) == pytest.approx(np.ptp(sphere.vertices, axis=0), rel=0.05)
    same_v, same_f = cluster_vertices(sphere.vertices, sphere.faces, 10 ** 6)
    assert len(same_f) == len(sphere.faces)


def test_bad_scenes_are_input_errors(tmp_path):
    with pytest.raises(InputError, match="scene not found"):
        scene_payload(tmp_path / "missing.glb")
    bad = tmp_path / "bad.glb"
    bad.write_bytes(b"not a gltf")
    with pytest.raises(InputError, match="bad.glb"):
        scene_payload(bad)
    with pytest.raises(InputError, match="no scenes"):
        write_scene_viewer(tmp_path / "v.html", {})


def test_the_page_draws_each_scene_in_chromium_without_errors(tmp_path):
    page = write_scene_viewer(tmp_path / "grasps.html", {"mug_006 (lifted)": _glb(tmp_path / "a.glb"),
                                                         "pan <b>x</b>": _glb(tmp_path / "b.glb", 1)})
    text = page.read_text()
    assert text.count("<canvas") == 2 and "pan &lt;b&gt;x&lt;/b&gt;" in text
    payload = re.search(r'bigraspView\(document.getElementById\("scene0"\), (\{.*?\})\);</script>', text).group(1)
    assert len(json.loads(payload)["meshes"]) == 2
    dom = _render(page, tmp_path, "--dump-dom")
    assert dom.returncode == 0, dom.stderr[-2000:]
    assert _console_lines(dom.stderr) == []
    shot = tmp_path / "shot.png"
    res = _render(page, tmp_path, f"--screenshot={shot}")
    assert res.returncode == 0 and _console_lines(res.stderr) == []
    with Image.open(shot) as im:
        px = np.asarray(im.convert("RGB"), dtype=np.int64)
    orange = (np.abs(px[..., 0] - 235) < 60) & (np.abs(px[..., 1] - 125) < 60) & (px[..., 2] < 110)
    grey = (np.abs(px - px[..., :1]).max(-1) < 8) & (px[..., 0] > 40) & (px[..., 0] < 200)
    assert orange.sum() > 200 and grey.sum() > 2000           # the hand and the object are drawn, shaded
