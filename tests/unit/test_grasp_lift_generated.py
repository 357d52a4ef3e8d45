"""Regression (issue 4): a bimanual grasp of a generated kitchen pot, optimised onto its human
handle annotation, lifts it in simulation (rise >= 13 cm, tilt <= 15 degrees, not dropped)."""
import numpy as np
import pytest

from bigrasp.annotation.bimanual import bimanual_labels
from bigrasp.annotation.rank_fit import single_hand_saliency
from bigrasp.grasp.study import GraspStudyConfig, grasp_trial, targets_for
from bigrasp.objects.families import generate_object
from bigrasp.objects.frame import frame_from_mesh
from bigrasp.objects.sampling import sample_surface
from bigrasp.records import ObjectRecord


def generated_record(category: str, seed: int, folder, n: int = 2000) -> ObjectRecord:
    """One generated object with sampled points, single-hand saliency and bimanual labels."""
    pm = generate_object(category, seed)
    mesh_path = folder / f"{pm.name}.obj"
    pm.mesh.export(mesh_path)
    s = sample_surface(pm.mesh, n, seed=seed, face_parts=pm.face_parts)
    fr = frame_from_mesh(pm.mesh, s.points)
    sal = single_hand_saliency(s.points, s.normals, s.part_ids, category, rng=np.random.default_rng(seed + 1)).s
    lab = bimanual_labels(s.points, s.normals, s.part_ids, category, fr.center,
                          rng=np.random.default_rng(seed + 2)).labels
    return ObjectRecord(pm.name, category, "test", s.points.astype(np.float32), s.normals.astype(np.float32),
                        s.part_ids, sal.astype(np.float32), lab, fr.center, fr.scale, str(mesh_path))


@pytest.mark.slow
def test_bimanual_annotation_grasp_lifts_a_generated_kitchen_pot(tmp_path):
    rec = generated_record("kitchen_pot", 2, tmp_path)
    cfg = GraspStudyConfig(mode="separate")
    cfg.lift.object.cache_dir = str(tmp_path / "vhacd")
    left, right = targets_for("annotation", rec, rng=np.random.default_rng(0), cfg=cfg)
    row = grasp_trial(rec, "annotation", left, right, cfg, work_dir=tmp_path / "trial", picture=False)
    assert row["success"], row
    assert row["lift_height"] >= 0.13 and row["tilt_deg"] <= 15.0 and not row["dropped"]
    assert row["n_contacts_left"] > 0 and row["n_contacts_right"] > 0
