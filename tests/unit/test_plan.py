from pathlib import Path

from bigrasp.datasets import DataConfig
from bigrasp.datasets.plan import guess_category, plan_generated, plan_meshes


def test_generated_plan_is_seeded_and_split():
    cfg = DataConfig(categories=["mug", "pan"], objects_per_category=5, train_per_category=2)
    a, b = plan_generated(cfg, seed=7), plan_generated(cfg, seed=7)
    assert a == b and len(a) == 10
    assert [s.split for s in a if s.category == "mug"] == ["train", "train", "test", "test", "test"]
    assert len({s.seed for s in a}) == 10
    assert plan_generated(cfg, seed=8)[0].seed != a[0].seed


def test_mesh_plan_reports_every_candidate_but_skips_companions(tmp_path: Path):
    for name in ("a.obj", "b.stl", "notes.md", "a.labels.txt", "tex.png", "weird.xyz", "a.mtl"):
        (tmp_path / name).write_text("x")
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "a.obj").write_text("x")
    ids = [s.id for s in plan_meshes(tmp_path, 0)]
    assert ids == ["a", "b", "a_2", "weird_xyz"]


def test_category_guess_from_folder_or_name():
    assert guess_category(Path("ycb/mug/ycb_025_mug.obj")) == "mug"
    assert guess_category(Path("ycb/kettle_pitcher/x.obj")) == "kettle"
    assert guess_category(Path("stuff/my_hammer.obj")) == "tool"
    assert guess_category(Path("stuff/blob.obj")) == "unknown"
