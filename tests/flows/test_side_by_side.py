"""Commands run side by side in one project home: each completes, and what it prints ends with
its own lines, without tracebacks from the orchestration layer."""
from __future__ import annotations

import pytest
import trimesh

from .test_signals import _start

pytestmark = pytest.mark.slow


def test_two_prepares_at_once_complete_with_clear_errors_only(tmp_path):
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    trimesh.creation.box((0.1, 0.06, 0.04)).export(meshes / "box.obj")
    trimesh.creation.cylinder(0.04, 0.1).export(meshes / "can.obj")
    (meshes / "broken.stl").write_text("solid nothing\nendsolid\n")
    home = tmp_path / "home"
    procs = [_start(home, "prepare", "data=meshes", f"data.path={meshes}", "data.name=side") for _ in range(2)]
    for proc, err in procs:
        out, _ = proc.communicate(timeout=600)
        text = err.read_text()
        assert proc.returncode == 1, text[-2000:]                   # the broken file is an error ...
        assert "dataset:" in out and "(2 objects)" in out, text[-3000:]   # ... and the two good ones are kept
        assert f"error: {meshes / 'broken.stl'}: not a mesh" in text
        assert "Traceback" not in text, text[-3000:]
