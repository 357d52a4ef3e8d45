"""Tests for bigrasp.reporting.markdown: report.md content and links, the report.png overview."""
from __future__ import annotations

import os
import re

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from bigrasp.errors import InputError
from bigrasp.reporting import write_pipeline_report

SOLID = {"mug_0": (255, 0, 0), "pan_3": (0, 160, 0)}


def _solid_png(path, rgb):
    Image.new("RGB", (60, 40), rgb).save(path)
    return path


@pytest.fixture
def report_inputs(tmp_path):
    pics = tmp_path / "pictures"
    pics.mkdir()
    pictures = {name: [_solid_png(pics / f"{name} {k}.png", rgb) for k in range(2)] for name, rgb in SOLID.items()}
    table = pd.DataFrame({"test/bcacr": [0.81, 0.64], "test/balance_ok_rate": [0.9, 0.5]},
                         index=pd.Index(["mug", "pan"], name="category"))
    objects = [{"id": "mug_0", "category": "mug", "bcacr": 0.81}, {"id": "pan_3", "category": "pan", "balance": 0.02}]
    summary = {"epochs": 100, "test/bcacr": 0.725, "model": "bspn-abc123"}
    return dict(title="Pipeline run 7", summary=summary, category_table=table, object_rows=objects, pictures=pictures)


def test_report_markdown_content(tmp_path, report_inputs):
    extra = [("Grasp synthesis", "Lift success: **0.9**\n")]
    path = write_pipeline_report(tmp_path / "out", sections=extra, **report_inputs)
    text = path.read_text()
    assert path.name == "report.md" and text.startswith("# Pipeline run 7\n")
    assert "- **test/bcacr**: 0.725" in text and "- **model**: bspn-abc123" in text and "- **epochs**: 100" in text
    assert re.search(r"\| mug +\| +0\.810 \| +0\.900 \|", text)
    assert re.search(r"\| pan_3 +\| pan +\| +– \| +0\.020 \|", text)  # union of object keys, missing = dash
    assert text.index("## Metrics per category") < text.index("## Objects") < text.index("## Grasp synthesis")
    assert text.rstrip().endswith("Lift success: **0.9**")


def test_report_picture_links_are_relative_and_resolve(tmp_path, report_inputs):
    out = tmp_path / "out"
    text = write_pipeline_report(out, **report_inputs).read_text()
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert links[0] == "report.png" and len(links) == 1 + 4
    for link in links:
        assert not os.path.isabs(link) and " " not in link
        assert (out / link.replace("%20", " ")).is_file()


def test_report_png_shows_chart_and_pictures(tmp_path, report_inputs):
    write_pipeline_report(tmp_path, **report_inputs)
    with Image.open(tmp_path / "report.png") as im:
        px = np.asarray(im.convert("RGB"), dtype=np.int64)
    for rgb in list(SOLID.values()) + [(0x4C, 0x78, 0xA8)]:  # both pictures and the second bar colour
        assert (np.abs(px - np.array(rgb)).max(axis=2) < 12).sum() > 200


def test_report_overview_at_most_eight_pictures_round_robin(tmp_path, report_inputs):
    from bigrasp.reporting.markdown import _overview_pictures
    many = {f"obj{i}": [tmp_path / f"{i}_{k}.png" for k in range(3)] for i in range(3)}
    chosen = _overview_pictures(many)
    assert len(chosen) == 8
    assert [name for name, _ in chosen[:3]] == ["obj0", "obj1", "obj2"]
    assert chosen[3][1].name == "0_1.png"


def test_report_missing_picture_is_an_input_error(tmp_path, report_inputs):
    report_inputs["pictures"]["ghost"] = [tmp_path / "nope.png"]
    with pytest.raises(InputError, match="nope.png: picture not found"):
        write_pipeline_report(tmp_path / "out", **report_inputs)


def test_report_without_pictures_or_rows(tmp_path, report_inputs):
    report_inputs.update(pictures={}, object_rows=[])
    text = write_pipeline_report(tmp_path, **report_inputs).read_text()
    assert "_No pictures._" in text and "_Empty._" in text and (tmp_path / "report.png").is_file()
