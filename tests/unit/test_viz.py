"""Tests for bigrasp.viz pictures: files written, valid PNGs, label colours present in the pixels."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from bigrasp.objects.families import generate_object
from bigrasp.viz import (render_part_mesh, save_bar_chart, save_category_picture, save_gallery, save_maps_picture,
                         save_saliency_picture)
from bigrasp.viz._figure import LEFT_COLOR, RIGHT_COLOR, new_figure

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _png_size(path) -> tuple[int, int]:
    assert path.read_bytes()[:8] == PNG_MAGIC
    with Image.open(path) as im:
        return im.size


def _count_color(path, hex_color: str, tol: int = 40) -> int:
    rgb = np.array([int(hex_color[i:i + 2], 16) for i in (1, 3, 5)])
    with Image.open(path) as im:
        px = np.asarray(im.convert("RGB"), dtype=np.int64)
    return int((np.abs(px - rgb).max(axis=2) < tol).sum())


@pytest.fixture(scope="module")
def cloud():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(1500, 3)) * [0.05, 0.04, 0.06]  # (N, 3)
    sal = np.exp(-np.linalg.norm(pts - pts[0], axis=1) / 0.03)
    labels = np.zeros(1500, dtype=int)
    labels[pts[:, 0] > 0.04] = 1
    labels[pts[:, 0] < -0.04] = 2
    return pts, sal, labels


def test_render_part_mesh_draws_all_faces():
    pm = generate_object("mug", 0)
    fig = new_figure(3, 3)
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    coll = render_part_mesh(pm, ax)
    assert len(coll.get_facecolor()) == len(pm.mesh.faces)


def test_render_subsamples_big_meshes():
    pm = generate_object("kettle", 0)
    fig = new_figure(3, 3)
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    assert len(render_part_mesh(pm, ax, max_faces=500).get_facecolor()) == 500


def test_gallery_and_category_picture(tmp_path):
    objs = {c: [generate_object(c, s) for s in range(2)] for c in ("mug", "vase")}
    w, h = _png_size(save_gallery(objs, tmp_path / "g" / "gallery.png"))
    assert w > 300 and h > 300
    w, h = _png_size(save_category_picture("mug", objs["mug"], tmp_path / "mug.png"))
    assert w > 300 and h > 200


def test_saliency_picture_shows_both_hand_colours(tmp_path, cloud):
    pts, sal, labels = cloud
    with_hands = save_saliency_picture(pts, sal, labels, tmp_path / "sal.png", title="test")
    without = save_saliency_picture(pts, sal, np.zeros_like(labels), tmp_path / "none.png")
    w, h = _png_size(with_hands)
    assert w > 400 and h > 400
    for color in (RIGHT_COLOR, LEFT_COLOR):  # the legend alone shows a few pixels of each
        assert _count_color(with_hands, color) > 5 * max(_count_color(without, color), 20)


def test_maps_picture_with_contacts(tmp_path, cloud):
    pts, sal, labels = cloud
    path = save_maps_picture(pts, {"S": sal, "B": 1 - sal, "B_r": sal ** 2}, labels, tmp_path / "maps.png",
                             contacts={"left": pts[:2], "right": pts[2:3]})
    w, _ = _png_size(path)
    assert w > 1000  # four columns


def test_maps_picture_rejects_bad_shapes(tmp_path, cloud):
    pts, sal, labels = cloud
    with pytest.raises(ValueError, match="saliency"):
        save_saliency_picture(pts, sal[:-1], labels, tmp_path / "x.png")


@pytest.mark.parametrize("table", [{"mug": 0.8, "pot": 0.7, "pan": 0.9}, pd.Series({"a": 1.0, "b": -0.5})])
def test_bar_chart(tmp_path, table):
    w, h = _png_size(save_bar_chart(table, tmp_path / "bar.png", "Grasp coverage", "coverage"))
    assert w > 200 and h > 200


def test_overview_charts_only_the_named_columns(tmp_path):
    from bigrasp.errors import InputError
    from bigrasp.viz import save_overview_picture
    table = pd.DataFrame({"bcacr": [0.5, 0.8], "n_objects": [10, 10]}, index=["mug", "pan"])
    a = save_overview_picture(table, [], tmp_path / "a.png", chart_columns=["bcacr"])
    b = save_overview_picture(table, [], tmp_path / "b.png")
    assert a.read_bytes() != b.read_bytes()                  # the count column is drawn only in b
    with pytest.raises(InputError, match="nope"):
        save_overview_picture(table, [], tmp_path / "c.png", chart_columns=["nope"])
