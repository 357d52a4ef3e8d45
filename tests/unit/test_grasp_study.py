"""The grasp study: method targets, masses, agreement, Q1 plumbing, summaries, and whole trials on a box."""
import json

import numpy as np
import pytest
import trimesh

from bigrasp.configs import from_mapping
from bigrasp.errors import InputError
from bigrasp.grasp.agreement import annotation_agreement, labels_at
from bigrasp.grasp.planners import longest_horizontal_axis
from bigrasp.grasp.masses import CATEGORY_MASSES, object_mass
from bigrasp.grasp.problem import GraspOptConfig
from bigrasp.grasp.study import (GraspStudyConfig, facing_targets, grasp_q1, grasp_trial, patch_targets,
                                 sim_contacts_in_mesh_frame,
                                 subsample, summarise_trials, table1, targets_for)
from bigrasp.records import ObjectRecord
from scipy.spatial import cKDTree

PATCH_Y, PATCH_Z = 0.05, 0.04


def box_record(folder, extents=(0.12, 0.24, 0.12), name="box", category="pot") -> ObjectRecord:
    """A box centred at the origin: right label on a patch of the +x face, left on the -x face,
    single-hand saliency peaked at the +x face centre."""
    mesh = trimesh.creation.box(extents=extents)
    path = folder / f"{name}.obj"
    mesh.export(path)
    pts, faces = trimesh.sample.sample_surface_even(mesh, 1500, seed=0)
    hx = extents[0] / 2
    patch = (np.abs(pts[:, 1]) < PATCH_Y) & (np.abs(pts[:, 2]) < PATCH_Z)
    labels = np.zeros(len(pts), np.int64)
    labels[patch & (pts[:, 0] > hx - 1e-4)] = 1
    labels[patch & (pts[:, 0] < -hx + 1e-4)] = 2
    sal = np.exp(-np.linalg.norm(pts - [hx, 0, 0], axis=1) ** 2 / 0.03 ** 2)
    return ObjectRecord(name, category, "test", pts.astype(np.float32), mesh.face_normals[faces].astype(np.float32),
                        np.zeros(len(pts), np.int64), sal.astype(np.float32), labels, np.zeros(3),
                        float(np.linalg.norm(pts, axis=1).max()), str(path))


@pytest.fixture(scope="module")
def box(tmp_path_factory):
    return box_record(tmp_path_factory.mktemp("box"))


# --- targets ---------------------------------------------------------------------------------

def test_annotation_targets_are_the_labelled_points(box):
    left, right = targets_for("annotation", box)
    assert len(left) == (box.labels == 2).sum() and len(right) == (box.labels == 1).sum()
    assert (left[:, 0] < -0.059).all() and (right[:, 0] > 0.059).all()


def test_single_targets_are_one_right_hand_on_the_saliency_peak(box):
    left, right = targets_for("single", box, cfg=GraspStudyConfig(single_target_radius=0.03, single_target_max_points=32))
    assert left is None
    assert len(right) > 0 and np.linalg.norm(right - [0.06, 0, 0], axis=1).max() <= 0.035
    wide = targets_for("single", box)[1]                                  # the default: 5 cm, 256 points
    peak = np.asarray(box.points, float)[np.argmax(box.saliency)]
    reach = np.linalg.norm(wide - peak, axis=1)
    assert len(wide) > len(right) and 0.035 < reach.max() <= 0.05        # the region's radius and cap are the config's
    capped = targets_for("single", box, cfg=GraspStudyConfig(single_target_radius=0.05, single_target_max_points=10))[1]
    assert len(capped) == 10 and np.linalg.norm(capped - peak, axis=1).max() <= np.sort(reach)[9] + 1e-9  # the nearest


@pytest.mark.parametrize("method", ["force_closure", "two_slice"])
def test_planner_targets_put_the_left_hand_on_the_negative_side(box, method):
    left, right = targets_for(method, box, rng=np.random.default_rng(3))
    axis = longest_horizontal_axis(np.asarray(box.points, float))   # +-y: the box is 0.24 m long in y
    assert abs(axis[1]) > 0.99
    assert len(left) and len(right)
    assert left.mean(0) @ axis < right.mean(0) @ axis


def test_ours_passes_the_given_contacts_and_checks_them(box):
    contacts = {"left": np.zeros((4, 3)), "right": np.ones((5, 3))}
    left, right = targets_for("ours", box, contacts)
    assert left.shape == (4, 3) and right.shape == (5, 3) and (right == 1).all()
    with pytest.raises(InputError):
        targets_for("ours", box)
    with pytest.raises(InputError):
        targets_for("grasp_everything", box)


def test_annotation_without_labels_is_an_input_error(box):
    bare = ObjectRecord(**{**box.__dict__, "labels": np.zeros_like(box.labels)})
    with pytest.raises(InputError, match="label"):
        targets_for("annotation", bare)


def test_subsample_keeps_at_most_k_distinct_rows():
    pts = np.arange(300, dtype=float).reshape(100, 3)
    sub = subsample(pts, 32, np.random.default_rng(0))
    assert sub.shape == (32, 3) and len(np.unique(sub[:, 0])) == 32
    assert subsample(pts[:5], 32, np.random.default_rng(0)).shape == (5, 3)


def test_patch_targets_keep_one_hand_sized_patch_of_an_arc():
    # a half circle of radius 0.12 m (half a pan's rim): its centroid lies in the air inside it
    t = np.linspace(0.0, np.pi, 61)
    arc = np.stack([0.12 * np.cos(t), 0.12 * np.sin(t), np.zeros_like(t)], axis=1)
    kept = patch_targets(arc, 0.05, 8)
    centre = arc[30]                                               # the arc's middle, nearest the centroid
    assert np.allclose(np.linalg.norm(kept - centre, axis=1).max() <= 0.05, True)
    assert len(kept) == int((np.linalg.norm(arc - centre, axis=1) <= 0.05).sum()) and 8 <= len(kept) < 61
    assert np.linalg.norm(kept.mean(0) - centre) < 0.01          # the hand is drawn to the rim, not the air
    assert patch_targets(arc, None, 8) is arc and patch_targets(None, 0.05, 8) is None
    assert len(patch_targets(arc, 0.005, 8)) == len(arc)           # too few would remain: all stay


def _bar_record(folder, mass):
    """A 40 cm bar lying on the table (4 cm square), its centre of mass at its middle; S peaks at
    its end (1.0) and less at its middle (0.9): a pan's handle and its body, in one shape."""
    from types import SimpleNamespace
    mesh = trimesh.creation.box(extents=(0.40, 0.04, 0.04))
    mesh.apply_translation([0.0, 0.0, 0.02])
    path = folder / "bar.obj"
    mesh.export(path)
    pts, faces = trimesh.sample.sample_surface_even(mesh, 3000, seed=0)
    bump = lambda c, h: h * np.exp(-np.linalg.norm(pts - c, axis=1) ** 2 / 0.03 ** 2)  # noqa: E731
    sal = np.maximum(bump([0.18, 0.0, 0.02], 1.0), bump([0.0, 0.0, 0.02], 0.9))
    return SimpleNamespace(id="bar", category="pan", points=pts, normals=mesh.face_normals[faces], saliency=sal,
                           center=np.array([0.0, 0.0, 0.02]), mesh_path=str(path), mass=mass, mass_source="user")


def test_single_targets_move_to_a_salient_patch_that_can_hold_the_object(tmp_path):
    from dataclasses import replace

    from bigrasp.grasp.holdability import target_hold_force
    from bigrasp.grasp.study import single_targets, trial_targets
    bar = _bar_record(tmp_path, 2.0)
    on = replace(GraspStudyConfig(), single_target_holdable=True)
    hold = lambda t: target_hold_force([trial_targets(t, bar, on, np.random.default_rng(on.seed))],  # noqa: E731
                                       bar.points, bar.normals, bar.center, bar.mass)
    off = replace(on, single_target_holdable=False)
    peak = single_targets(bar, off)                              # off: the most salient point's patch
    assert peak.mean(0)[0] > 0.15 and hold(peak) > 2 * on.lift.fingertip_force   # 2 kg on a 18 cm lever
    moved = single_targets(bar, on)
    assert abs(moved.mean(0)[0]) < 0.03                          # the middle: the salient patch that holds
    assert hold(moved) <= on.lift.fingertip_force
    # a patch asked to hold with less than a contact of the middle needs: none in the salient
    # region does, so the peak's; with more than the lift test's fingertip force, still the middle
    need = hold(moved)
    assert np.array_equal(single_targets(bar, replace(on, single_target_force=0.5 * need)), peak)
    assert np.array_equal(single_targets(bar, replace(on, single_target_force=2 * on.lift.fingertip_force)), moved)
    with pytest.raises(ValueError, match="single_target_force"):
        replace(on, single_target_force=0.0).validate()
    # nothing in the salient region can carry 50 kg, and a mass unknown gives nothing to hold: the peak's patch
    assert np.array_equal(single_targets(_bar_record(tmp_path, 50.0), on), peak)
    unknown = _bar_record(tmp_path, None)
    unknown.category = "unknown"
    assert np.array_equal(single_targets(unknown, on), peak)


def test_off_support_drops_the_face_the_object_rests_on(box):
    from bigrasp.grasp.study import off_support
    pts, nrm = np.asarray(box.points, float), np.asarray(box.normals, float)
    z0 = pts[:, 2].min()
    bottom = pts[nrm[:, 2] < -0.99]
    low_side = pts[(nrm[:, 0] > 0.99) & (pts[:, 2] < z0 + 0.002)]      # a side face at the table's height
    top = pts[nrm[:, 2] > 0.99]
    assert len(bottom) and len(low_side) and len(top)
    # the bottom goes; the side's points as low as it (facing sideways) and the top stay, in order
    kept = off_support(np.concatenate([bottom, low_side, top]), box, 0.003)
    assert np.array_equal(kept, np.concatenate([low_side, top]))
    assert len(off_support(bottom, box, 0.003)) == 0 and len(off_support(np.zeros((0, 3)), box, 0.003)) == 0
    # facing down but higher than the band above the lowest sample: kept (the band is a height)
    above = bottom[np.abs(bottom[:, :2]).max(1) < 0.02] + [0.0, 0.0, 0.01]
    assert len(above) and np.array_equal(off_support(above, box, 0.003), above)
    with pytest.raises(ValueError, match="single_target_support_band"):
        GraspStudyConfig(single_target_support_band=0.0).validate()


def test_facing_targets_drop_the_top_face_of_a_box(box):
    pts, nrm = np.asarray(box.points), np.asarray(box.normals)
    top, side = pts[nrm[:, 2] > 0.99], pts[nrm[:, 0] > 0.99]
    kept = facing_targets(np.concatenate([top, side]), box, 0.7, 8)
    assert len(kept) == len(side) and np.allclose(kept, side)       # only the +x face stays
    assert np.array_equal(facing_targets(side, box, 0.7, 8), side)  # nothing faces up: unchanged
    # too few would remain: every target stays (a hand whose whole region faces up keeps it)
    few = np.concatenate([top, side[:3]])
    assert len(facing_targets(few, box, 0.7, 8)) == len(few)
    assert facing_targets(top, box, None, 8) is top and facing_targets(None, box, 0.7, 8) is None


# --- masses ----------------------------------------------------------------------------------

def test_generated_categories_get_the_table_mass(tmp_path):
    kettle = object_mass(tmp_path / "kettle_0003.obj", "kettle", ycb_sources=None)
    assert kettle == (CATEGORY_MASSES["kettle"], "category")
    assert object_mass(tmp_path / "thing.obj", "unknown_cat", ycb_sources=None) == (None, "density")


def test_ycb_files_get_their_real_mass(tmp_path):
    sources = tmp_path / "SOURCES.md"
    sources.write_text("| file | object | real mass (kg, YCB sheet) |\n|---|---|---|\n"
                       "| mug/ycb_025_mug.obj | mug | 0.118 |\n")
    assert object_mass("/anywhere/mug/ycb_025_mug.obj", "mug", ycb_sources=sources) == (0.118, "ycb")
    assert object_mass("/anywhere/mug_0001.obj", "mug", ycb_sources=sources) == (0.35, "category")


def test_predict_simulates_a_ycb_scan_at_its_real_mass(tmp_path):
    """`bigrasp predict --simulate` writes the mesh it simulates under the input's name, so the
    mass lookup by stem still finds the scan's real mass (``bigrasp.grasp.predict_grasp.simulator_mesh_path``)."""
    from bigrasp.grasp.predict_grasp import simulator_mesh_path

    sources = tmp_path / "SOURCES.md"
    sources.write_text("| file | object | real mass (kg, YCB sheet) |\n|---|---|---|\n"
                       "| other/ycb_029_plate.obj | plate | 0.279 |\n")
    sim_mesh = simulator_mesh_path(tmp_path / "pred" / "ycb_029_plate", "/data/other/ycb_029_plate.obj")
    assert sim_mesh.parent == tmp_path / "pred" / "ycb_029_plate"
    assert object_mass(sim_mesh, "unknown", ycb_sources=sources) == (0.279, "ycb")


def test_predict_checks_its_grasp_in_simulation_only_when_asked_and_simulating():
    from bigrasp.grasp.predict_grasp import predict_method

    assert predict_method({}, simulate=True) == "ours"
    assert predict_method({"check": True}, simulate=True) == "ours_checked"
    assert predict_method({"check": True}, simulate=False) == "ours"


def test_the_shared_ycb_table_is_found_by_default():
    from bigrasp.grasp.masses import DEFAULT_YCB_SOURCES, _locate
    if not _locate(DEFAULT_YCB_SOURCES).is_file():
        pytest.skip("shared YCB meshes not present")
    assert object_mass("ycb/mug/ycb_025_mug.obj", "mug") == (0.118, "ycb")


# --- agreement, contacts, Q1 -----------------------------------------------------------------

def test_agreement_counts_matching_labels(box):
    right_face, left_face = np.array([[0.06, 0.0, 0.0]]), np.array([[-0.06, 0.0, 0.0]])
    assert labels_at(right_face, box.points, box.labels)[0] == 1
    both = {"left": left_face, "right": right_face}
    assert annotation_agreement(both, box.points, box.labels) == 1.0
    swapped = {"left": right_face, "right": left_face}
    assert annotation_agreement(swapped, box.points, box.labels) == 0.0
    half = {"right": np.concatenate([right_face, [[0.0, 0.0, 0.06]]])}     # one on the label, one on the top
    assert annotation_agreement(half, box.points, box.labels) == 0.5
    assert annotation_agreement({"right": left_face}, box.points, box.labels, single=True) == 1.0
    assert np.isnan(annotation_agreement(both, box.points, np.zeros_like(box.labels)))


def test_sim_contacts_are_mapped_back_onto_the_surface(box):
    pts = np.asarray(box.points, float)
    true = pts[[10, 500, 900]]
    lifted = true + np.array([0.004, -0.003, 0.06 + 0.14])     # ground shift 0.06, rise 0.14, a small drift
    back = sim_contacts_in_mesh_frame(lifted, 0.14, 0.06, cKDTree(pts), pts)
    assert np.abs(back - true).max() < 0.006


def test_q1_of_opposite_face_patches_is_positive_and_of_one_face_zero(box):
    q1_cfg, tree = GraspStudyConfig().q1, cKDTree(np.asarray(box.points, float))
    left, right = targets_for("annotation", box)
    assert grasp_q1({"left": left, "right": right}, box, q1_cfg, tree) > 0.0
    assert grasp_q1({"right": right}, box, q1_cfg, tree) == 0.0


# --- summaries -------------------------------------------------------------------------------

def _rows():
    rows = []
    for method, wins in (("single", (1, 0, 0, 0)), ("ours", (1, 1, 1, 0))):
        for cat in ("mug", "pan"):
            rows += [{"method": method, "category": cat, "success": bool(w), "q1": 0.1 * w, "agreement": 0.5}
                     for w in wins]
    return rows


def test_summary_gives_rates_means_and_counts():
    s = summarise_trials(_rows()).set_index(["method", "category"])
    assert s.loc[("single", "mug"), "success_rate"] == 0.25 and s.loc[("ours", "pan"), "success_rate"] == 0.75
    assert s.loc[("ours", "mug"), "q1"] == pytest.approx(0.075) and s.loc[("ours", "mug"), "n"] == 4


def test_summary_averages_the_jittered_lift_rate_only_where_measured():
    assert "lift_rate" not in summarise_trials([{**r, "lift_rate": None} for r in _rows()])
    rated = [{**r, "lift_rate": 0.5 if r["method"] == "ours" else 0.0} for r in _rows()]
    s = summarise_trials(rated).set_index(["method", "category"])
    assert s.loc[("ours", "mug"), "lift_rate"] == 0.5 and s.loc[("single", "mug"), "lift_rate"] == 0.0


def test_negative_lift_repeats_are_a_config_error():
    with pytest.raises(InputError, match="lift_repeats"):
        from_mapping(GraspStudyConfig, {"lift_repeats": -1}, "grasp.study")


def test_table1_rows_are_single_handed_and_ours():
    t = table1(_rows() + [{"method": "two_slice", "category": "mug", "success": True}])
    assert list(t.index) == ["single-handed", "ours"]
    assert t.loc["ours", "mug"] == 0.75 and t.loc["single-handed", "mean"] == 0.25


# --- whole trials (optimiser + PyBullet) -----------------------------------------------------

def _small_cfg(tmp_path, **kw) -> GraspStudyConfig:
    cfg = GraspStudyConfig(opt=GraspOptConfig(n_init=16, steps=80), contact_points_per_hand=16,
                           hand_cache_dir=str(tmp_path / "hands"), **kw)
    cfg.lift.object.cache_dir = str(tmp_path / "vhacd")
    return cfg


@pytest.mark.slow
def test_bimanual_annotation_trial_lifts_the_box_and_writes_matching_files(box, tmp_path):
    left, right = targets_for("annotation", box)
    cfg = _small_cfg(tmp_path, mode="joint", masses={"pot": 0.4},   # a light box: a firm clamp must hold it
                     lift_repeats=2, lift_jitter_m=0.0)              # unjittered repeats: the same lift again
    row = grasp_trial(box, "annotation", left, right, cfg, work_dir=tmp_path / "t")
    assert row["success"], row
    assert row["lift_rate"] == 1.0
    assert row["n_contacts_left"] > 0 and row["n_contacts_right"] > 0 and row["q1"] > 0
    assert row["agreement"] > 0.5 and row["mass"] == 0.4 and row["mode"] == "joint"
    sim = json.loads((tmp_path / "t" / "sim.json").read_text())
    grasp = json.loads((tmp_path / "t" / "grasp.json").read_text())
    assert sim["success"] == row["success"] and sim["trial"]["q1"] == pytest.approx(row["q1"])
    assert sim["lift_height"] == pytest.approx(row["lift_height"]) and sim["object_mass"] == row["mass"]
    assert set(grasp["hands"]) == {"left", "right"} and len(grasp["hands"]["right"]["joints"]) == 20
    assert (tmp_path / "t" / "grasp.png").is_file() and (tmp_path / "t" / "sim.png").is_file()
    import trimesh
    scene = trimesh.load(tmp_path / "t" / "scene.glb")                   # the posed hands on the box, metres
    assert {"object", "left_hand", "right_hand"} <= set(scene.geometry)
    assert np.allclose(scene.geometry["object"].bounds, trimesh.load(box.mesh_path, force="mesh").bounds, atol=1e-6)
    assert np.linalg.norm(scene.geometry["right_hand"].centroid - box.center) < 0.3


@pytest.mark.slow
def test_single_hand_on_a_heavy_wide_box_fails(tmp_path):
    heavy = box_record(tmp_path, extents=(0.3, 0.4, 0.25), name="bigbox", category="kitchen_pot")
    left, right = targets_for("single", heavy)
    cfg = _small_cfg(tmp_path, masses={"kitchen_pot": 5.0}, lift_repeats=2)   # jittered 2 mm: still no lift
    row = grasp_trial(heavy, "single", left, right, cfg, work_dir=tmp_path / "s", picture=False)
    assert not row["success"] and row["lift_height"] < 0.05 and row["lift_rate"] == 0.0
    assert row["n_contacts_left"] == 0 and row["mode"] == "single" and row["mass"] == 5.0
    assert not (tmp_path / "s" / "sim.png").exists()


def test_trial_without_simulation_writes_no_sim_files(box, tmp_path):
    left, right = targets_for("annotation", box)
    cfg = _small_cfg(tmp_path)
    cfg.lift.object.cache_dir = str(tmp_path / "no-vhacd")
    row = grasp_trial(box, "annotation", left, right, cfg, work_dir=tmp_path / "n", picture=False,
                      simulate=False)
    assert not (tmp_path / "n" / "sim.json").exists() and (tmp_path / "n" / "grasp.json").is_file()
    assert not (tmp_path / "no-vhacd").exists()            # no decomposition either: nothing simulated
    assert "success" not in row and row["q1_opt"] >= 0 and row["agreement"] > 0.5


def test_hands_overlap_is_the_deepest_capsule_overlap_of_two_hands():
    from bigrasp.grasp.study import hands_overlap
    from bigrasp.grasp.types import HandGrasp
    pose = lambda side, x: HandGrasp(side, np.array([x, 0.0, 0.0]), np.array([0, 0, 0, 1.0]), np.zeros(20))  # noqa: E731
    assert hands_overlap([pose("left", 0.005), pose("right", 0.0)]) > 0.01      # two hands in one place
    assert hands_overlap([pose("left", 0.5), pose("right", 0.0)]) == 0.0
    assert hands_overlap([pose("right", 0.0)]) == 0.0
