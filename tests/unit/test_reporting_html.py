"""Tests for bigrasp.reporting.html: a self-contained page, checked statically and rendered in headless Chromium.

The Chromium tests skip when the browser is missing, unless ``CI`` is set: then they fail (CI installs it).
"""
from __future__ import annotations

import base64
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from bigrasp.errors import InputError
from bigrasp.reporting import write_html_report

RED, GREEN = (230, 20, 20), (20, 170, 60)
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--enable-logging=stderr", "--v=0", "--window-size=1200,1600")


def _solid_png(path: Path, rgb, size=(200, 120)) -> Path:
    Image.new("RGB", size, rgb).save(path)
    return path


@pytest.fixture
def page(tmp_path) -> Path:
    table = pd.DataFrame({"mug": [0.8, 1.0], "pan": [0.75, float("nan")], "mean": [0.775, 1.0]},
                         index=pd.Index(["single-handed", "ours"], name="method"))
    objects = pd.DataFrame({"id": ["mug_0001", "<b>pan</b>"], "bcacr": [0.8125, 0.5]})
    chart = _solid_png(tmp_path / "chart.png", GREEN, size=(600, 200))
    gallery = [("mug_0001", _solid_png(tmp_path / "a.png", RED)), ("pan & lid", _solid_png(tmp_path / "b.png", RED))]
    return write_html_report(tmp_path / "out" / "report.html", title="Run <7> report",
                             tables={"Table 1: success rate": table, "Objects": objects},
                             charts={"Success by category": chart}, gallery=gallery, notes="seed 0\ntwo lines")


def test_html_is_self_contained(page, tmp_path):
    text = page.read_text()
    assert text.startswith("<!DOCTYPE html>") and "<script" not in text.lower()
    assert not re.search(r"""(src|href)\s*=\s*["'](?!data:)""", text)  # every src/href is a data URI
    assert not re.search(r"https?://|url\(|<link|@import", text)
    uris = re.findall(r'src="data:image/png;base64,([^"]+)"', text)
    assert len(uris) == 3
    assert base64.b64decode(uris[0]) == (tmp_path / "chart.png").read_bytes()


def test_html_escapes_text_and_formats_tables(page):
    text = page.read_text()
    assert "<title>Run &lt;7&gt; report</title>" in text and "&lt;b&gt;pan&lt;/b&gt;" in text
    assert "pan &amp; lid" in text and "<b>pan</b>" not in text
    assert "<td>0.812</td>" in text or "<td>0.813</td>" in text  # float_format "{:.3f}"
    assert "<td>–</td>" in text                                   # NaN shown as a dash
    assert 'class="dataframe report"' in text
    assert re.search(r"<th>method</th>\s*<th>mug</th>", text)   # index label in the corner: one header row


def test_html_gallery_dict_and_bad_images(tmp_path):
    pic = _solid_png(tmp_path / "p.png", RED)
    path = write_html_report(tmp_path / "g.html", title="t", tables={}, charts={}, gallery={"mugs": [pic, pic]})
    text = path.read_text()
    assert "<h3>mugs</h3>" in text and text.count("data:image/png;base64,") == 2
    with pytest.raises(InputError, match="unsupported image type"):
        write_html_report(tmp_path / "x.html", title="t", tables={}, charts={"c": tmp_path / "c.bmp"}, gallery=[])
    with pytest.raises(InputError, match="missing.png: image not found"):
        write_html_report(tmp_path / "x.html", title="t", tables={}, charts={},
                          gallery=[("m", tmp_path / "missing.png")])


def _chromium() -> str:
    found = shutil.which("chromium") or ("/usr/bin/chromium" if os.path.exists("/usr/bin/chromium") else None)
    if found is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is not installed but CI is set (CI must run: apt-get install -y chromium)")
        pytest.skip("chromium not installed (apt-get install -y chromium); this test fails instead when CI is set")
    return found


def _render(html: Path, tmp_path: Path, mode: str) -> subprocess.CompletedProcess:
    """Run headless Chromium on ``html`` with ``mode`` = ``--dump-dom`` or ``--screenshot=<png>``."""
    profile = tmp_path / f"profile{len(list(tmp_path.glob('profile*')))}"
    cmd = [_chromium(), *CHROMIUM_FLAGS, f"--user-data-dir={profile}", mode, html.resolve().as_uri()]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=60)


def _console_lines(stderr: str) -> list[str]:
    """Page console output and uncaught errors as Chromium logs them (``INFO:CONSOLE:1] "..."`` in
    recent builds, ``CONSOLE(12)`` in older ones). Chromium logs every console level as INFO, so a page
    with no scripts must produce none at all."""
    return [line for line in stderr.splitlines() if re.search(r"CONSOLE[:(]|Uncaught", line)]


def test_chromium_console_detection_catches_a_broken_page(tmp_path):
    bad = tmp_path / "bad.html"
    bad.write_text("<!DOCTYPE html><html><body><p>x</p><script>notDefined();</script></body></html>")
    result = _render(bad, tmp_path, "--dump-dom")
    assert result.returncode == 0
    assert any("Uncaught ReferenceError" in line for line in _console_lines(result.stderr))


def test_chromium_renders_report_without_console_errors(page, tmp_path):
    dom = _render(page, tmp_path, "--dump-dom")
    assert dom.returncode == 0, dom.stderr[-2000:]
    assert _console_lines(dom.stderr) == []
    for cell in ("single-handed", "0.775", "mug_0001", "&lt;b&gt;pan&lt;/b&gt;", "Table 1: success rate", "two lines"):
        assert cell in dom.stdout
    shot = tmp_path / "shot.png"
    result = _render(page, tmp_path, f"--screenshot={shot}")
    assert result.returncode == 0, result.stderr[-2000:]
    assert _console_lines(result.stderr) == []
    with Image.open(shot) as im:
        px = np.asarray(im.convert("RGB"), dtype=np.int64)
    assert px.shape[:2] == (1600, 1200) and px.std() > 10  # not blank
    for rgb, area in ((RED, 2 * 250 * 150 * 0.9), (GREEN, 600 * 200 * 0.9)):  # thumbs shown 250 px wide
        assert (np.abs(px - np.array(rgb)).max(axis=2) < 8).sum() > area


@pytest.mark.parametrize("ci, outcome", [(None, pytest.skip.Exception), ("1", pytest.fail.Exception)])
def test_missing_chromium_skips_locally_and_fails_in_ci(monkeypatch, ci, outcome):
    monkeypatch.setattr(shutil, "which", lambda name: None)
    monkeypatch.setattr(os.path, "exists", lambda path: False)
    if ci is None:
        monkeypatch.delenv("CI", raising=False)
    else:
        monkeypatch.setenv("CI", ci)
    with pytest.raises(outcome, match="chromium"):
        _chromium()
