"""`bigrasp prepare` end to end at toy size, under the session-wide Prefect harness."""
from __future__ import annotations

import contextlib
import io
import shutil
from pathlib import Path

import numpy as np

from bigrasp.flows.cli import main
from bigrasp.datasets import load_dataset

TOY = ["data.categories=[mug,kettle]", "data.objects_per_category=2", "data.train_per_category=1", "data.val_per_category=0",
       "data.n_points=256", "data.workers=1", "crowd.n_workers=8", "data.name=toy"]


def run_cli(*argv: str) -> tuple[int, str, str]:
    """The command in-process; what it prints itself (not Prefect's log handler) is captured."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(argv))
    return code, out.getvalue(), err.getvalue()


def _mtimes(root: Path) -> dict[str, int]:
    return {str(p.relative_to(root)): p.stat().st_mtime_ns for p in root.rglob("*.npz")}


def test_prepare_builds_and_second_run_is_cached(prefect_harness, isolated_home):
    code, out, _ = run_cli("prepare", *TOY)
    assert code == 0
    root = isolated_home / "data" / "toy"
    ds = load_dataset(root)
    assert sorted(ds.manifest["category"].unique()) == ["kettle", "mug"]
    assert list(ds.manifest["split"].value_counts().sort_index()) == [2, 2]
    for rec in ds.records():
        assert rec.points.shape == (256, 3) and rec.labels.shape == (256,)
        assert 0.0 <= rec.saliency.min() and rec.saliency.max() <= 1.0
        assert (rec.labels == 1).any() and (rec.labels == 2).any()
        assert np.allclose(np.linalg.norm(rec.normalised_points, axis=1).max(), 1.0, atol=1e-4)
        assert Path(rec.mesh_path).is_file()
    before = _mtimes(root)
    assert run_cli("prepare", *TOY)[0] == 0
    assert _mtimes(root) == before  # served from the cache: nothing rewritten
    # deleting one stage file re-runs that stage only where needed, and the dataset is whole again
    next(iter((root / "stages" / "bimanual").glob("*.npz"))).unlink()
    assert run_cli("prepare", *TOY)[0] == 0
    assert len(load_dataset(root).records()) == 4
    assert "mug" in out and "train" in out
    # another plan overwrites the manifest; going back must not serve the old result over it
    three = [o.replace("objects_per_category=2", "objects_per_category=3") for o in TOY]
    assert run_cli("prepare", *three)[0] == 0
    assert len(load_dataset(root).records()) == 6
    assert run_cli("prepare", *TOY)[0] == 0
    assert len(load_dataset(root).records()) == 4


def test_a_changed_setting_upstream_rebuilds_every_stage_after_it(prefect_harness, isolated_home):
    """Each stage's key carries the one before's: more points sampled must give saliency and labels
    for those points (they were served stale, for the old points) and a new dataset stamp."""
    from bigrasp.flows.prepare import build_dataset
    from bigrasp.flows.cli import _compose

    cfg, _ = _compose([*TOY, "data.name=toy_chain"])
    first = build_dataset(cfg)
    cfg300, _ = _compose([*[o.replace("n_points=256", "n_points=300") for o in TOY], "data.name=toy_chain"])
    second = build_dataset(cfg300)
    for rec in load_dataset(second["root"]).records():
        assert rec.points.shape == (300, 3) and rec.saliency.shape == (300,) and rec.labels.shape == (300,)
    assert second["stamp"] != first["stamp"]
    assert build_dataset(cfg300)["stamp"] == second["stamp"]      # the same records: the same stamp


def _bad_files(folder: Path) -> dict[str, str]:
    (folder / "empty.obj").write_text("")
    (folder / "junk.stl").write_bytes(b"\x00\x01 not a mesh at all" * 3)
    (folder / "cloud.ply").write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                                      "property float y\nproperty float z\nend_header\n0 0 0\n1 0 0\n0 1 0\n")
    (folder / "flat.obj").write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n")
    (folder / "nan.obj").write_text("v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    return {"empty.obj": "empty", "junk.stl": "", "cloud.ply": "face", "flat.obj": "degenerate",
            "nan.obj": "NaN"}


def test_prepare_meshes_reports_bad_files_and_keeps_good_ones(prefect_harness, isolated_home, ycb_dir,
                                                              tmp_path):
    folder = tmp_path / "meshes"
    folder.mkdir()
    shutil.copy(ycb_dir / "ycb_025_mug.obj", folder / "ycb_025_mug.obj")
    expected = _bad_files(folder)
    code, _, err = run_cli("prepare", "data=meshes", f"data.path={folder}", "data.name=user",
                           "data.n_points=256", "data.workers=1")
    err = err.strip().splitlines()
    assert code == 1
    assert len(err) == len(expected), err
    for name, word in expected.items():
        line = next(l for l in err if name in l)
        assert line.startswith(f"error: {folder / name}: ") and word.lower() in line.lower()
        assert "Traceback" not in line
    ds = load_dataset(isolated_home / "data" / "user")
    assert list(ds.manifest["id"]) == ["ycb_025_mug"]
    assert ds.manifest["category"].iloc[0] == "mug"


def test_malformed_override_is_one_line(prefect_harness):
    code, _, err = run_cli("prepare", "data.no_such_key=3")
    assert code == 1
    err = err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: config")
