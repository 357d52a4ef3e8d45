from pathlib import Path

from bigrasp.datasets import DataConfig
from bigrasp.datasets.plan import guess_category, plan_generated, plan_meshes, stratified_train
from bigrasp.objects.families import family_style


def test_generated_plan_is_seeded_and_split():
    cfg = DataConfig(categories=["mug", "pan"], objects_per_category=5, train_per_category=2,
                     stratify_styles=False, val_per_category=0)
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
    (tmp_path / ".git" / "refs").mkdir(parents=True)
    (tmp_path / ".git" / "HEAD").write_text("ref: main")
    (tmp_path / ".git" / "refs" / "main").write_text("0" * 40)
    ids = [s.id for s in plan_meshes(tmp_path, 0)]
    assert ids == ["a", "b", "a_2", "weird_xyz"]                # nothing from the hidden .git/


def test_a_mesh_edited_in_place_changes_its_spec(tmp_path: Path):
    """The stage caches key on the specs: an edited mesh (or label file) must change its spec."""
    mesh = tmp_path / "a.obj"
    mesh.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    before = plan_meshes(tmp_path, 0)
    assert plan_meshes(tmp_path, 0) == before and before[0].mesh_hash
    mesh.write_text("v 0 0 0\nv 2 0 0\nv 0 1 0\nf 1 2 3\n")
    after = plan_meshes(tmp_path, 0)
    assert after[0].mesh_hash != before[0].mesh_hash and after[0].label_hash == before[0].label_hash
    (tmp_path / "a.labels.txt").write_text("0 0 0 1\n")
    assert plan_meshes(tmp_path, 0)[0].label_hash != after[0].label_hash


def test_category_guess_from_folder_or_name():
    assert guess_category(Path("ycb/mug/ycb_025_mug.obj")) == "mug"
    assert guess_category(Path("ycb/kettle_pitcher/x.obj")) == "kettle"
    assert guess_category(Path("stuff/my_hammer.obj")) == "tool"
    assert guess_category(Path("stuff/blob.obj")) == "unknown"


def test_stratified_train_covers_styles_round_robin():
    assert stratified_train(["top", "top", "side"], 2) == {0, 2}
    assert stratified_train(["a", "a", "a", "b", "c", "b"], 3) == {0, 3, 4}
    assert stratified_train(["a", "a", "b"], 3) == {0, 1, 2}
    assert stratified_train(["a", "b"], 5) == {0, 1}      # never more than there are objects
    assert stratified_train(["a", "b"], 0) == set()


def test_default_plan_trains_on_every_kettle_handle_style():
    """Seeds 0..2 of the kettles all have a top handle; with 3 training kettles the stratified
    split must also train on a side-handled one, and keep the split sizes. (The default's first
    6 already cover both.)"""
    cfg = DataConfig(categories=["kettle"], objects_per_category=13, train_per_category=3,
                     stratify_styles=True, val_per_category=0)
    plain = plan_generated(DataConfig(categories=["kettle"], objects_per_category=13, train_per_category=3,
                                      val_per_category=0),
                           seed=0)                                        # the plain split: first n_train
    default = plan_generated(DataConfig(categories=["kettle"]), seed=0)
    assert {family_style("kettle", s.seed) for s in default if s.split == "train"} == {"top", "side"}
    assert {family_style("kettle", s.seed) for s in plain if s.split == "train"} == {"top"}
    specs = plan_generated(cfg, seed=0)
    train = [s for s in specs if s.split == "train"]
    assert len(train) == 3 and len(specs) == 13
    assert {family_style("kettle", s.seed) for s in train} == {"top", "side"}
    assert [s.seed for s in specs] == [s.seed for s in plain]   # same objects, only the split moves


def test_validation_split_is_extra_objects_that_leave_train_and_test_unchanged():
    """``val_per_category`` objects per category follow the train and test objects: the 80 test
    objects stay the same with or without a validation split."""
    base = plan_generated(DataConfig(categories=["mug", "pan"], val_per_category=0), seed=0)
    with_val = plan_generated(DataConfig(categories=["mug", "pan"], val_per_category=3), seed=0)
    assert [s for s in with_val if s.split != "val"] == base
    val = [s for s in with_val if s.split == "val"]
    assert [s.id for s in val] == ["mug_016", "mug_017", "mug_018", "pan_016", "pan_017", "pan_018"]
    assert len({s.seed for s in with_val}) == len(with_val)          # no validation object repeats another
