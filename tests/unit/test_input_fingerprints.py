"""What the learning stages and the grasp trials key on: the content of the records (and meshes,
predicted contacts) they read, not the whole dataset, so objects joining another split recompute
nothing that does not read them."""
import numpy as np
import pytest
import trimesh

from bigrasp.datasets.store import records_fingerprint, write_manifest
from bigrasp.errors import InputError
from bigrasp.experiments.core import dataset_identity
from bigrasp.grasp.dataset_trial import trial_inputs
from bigrasp.records import ObjectRecord


def _record(root, oid, split="train", shift=0.0) -> ObjectRecord:
    mesh = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    mesh_path = root / "meshes" / f"{oid}.obj"
    mesh_path.parent.mkdir(exist_ok=True)
    mesh.export(mesh_path)
    pts = np.random.default_rng(0).normal(size=(64, 3)).astype(np.float32) + shift
    rec = ObjectRecord(oid, "mug", split, pts, pts / np.linalg.norm(pts, axis=1, keepdims=True),
                       np.zeros(64, np.int64), np.zeros(64, np.float32), np.zeros(64, np.int64),
                       np.zeros(3), 1.0, str(mesh_path))
    rec.save(root / f"{oid}.npz")
    return rec


def _manifest(root, recs):
    write_manifest(root, [{"id": r.id, "category": r.category, "split": r.split, "record": f"{r.id}.npz",
                           "mesh_path": r.mesh_path} for r in recs])


def test_the_records_fingerprint_covers_its_ids_alone(tmp_path):
    a, b = _record(tmp_path, "a"), _record(tmp_path, "b")
    _manifest(tmp_path, [a, b])
    before = records_fingerprint(tmp_path, ["a", "b"])
    ident = dataset_identity(tmp_path, ["b", "a"])
    assert ident == [str(tmp_path.resolve()), before, ["a", "b"]]
    _manifest(tmp_path, [a, b, _record(tmp_path, "v", split="val")])      # an object joins the validation split
    assert records_fingerprint(tmp_path, ["a", "b"]) == before
    assert dataset_identity(tmp_path, ["a", "b"]) == ident
    _record(tmp_path, "b")                                                # rewritten, the same arrays
    assert records_fingerprint(tmp_path, ["a", "b"]) == before
    _record(tmp_path, "b", shift=1e-3)                                    # resampled: another record
    assert records_fingerprint(tmp_path, ["a", "b"]) != before
    assert records_fingerprint(tmp_path, ["a"]) != records_fingerprint(tmp_path, ["a", "b"])


def test_a_missing_record_is_named(tmp_path):
    _record(tmp_path, "a")
    with pytest.raises(InputError) as err:
        records_fingerprint(tmp_path, ["a", "gone"])
    assert err.value.source.endswith("gone.npz") and "record missing" in err.value.reason


def test_a_trial_keys_on_the_content_it_reads_not_on_the_maps_folder(tmp_path):
    rec = _record(tmp_path, "a")
    _manifest(tmp_path, [rec])
    maps1, maps2 = tmp_path / "eval1", tmp_path / "eval2"
    for m in (maps1, maps2):
        m.mkdir()
        np.savez(m / "a.npz", left_idx=np.arange(5), right_idx=np.arange(5, 10))
    ours = trial_inputs(tmp_path, "a", "ours", maps1)
    assert trial_inputs(tmp_path, "a", "ours", maps2) == ours          # the same contacts elsewhere
    single = trial_inputs(tmp_path, "a", "single", maps1)
    assert single != ours
    np.savez(maps2 / "a.npz", left_idx=np.arange(6), right_idx=np.arange(6, 10))
    assert trial_inputs(tmp_path, "a", "ours", maps2) != ours          # other predicted contacts
    assert trial_inputs(tmp_path, "a", "single", maps2) == single      # the single hand never reads them
    (tmp_path / "meshes" / "a.obj").write_text((tmp_path / "meshes" / "a.obj").read_text() + "\n# edited\n")
    assert trial_inputs(tmp_path, "a", "single", maps1) != single      # an edited mesh
    with pytest.raises(InputError, match="grasp trial of a"):
        trial_inputs(tmp_path, "a", "ours", tmp_path / "nowhere")
