"""One trial of the grasp study on an object of a dataset: the object's record, its method's target
contacts (for ``ours`` the contacts the evaluate stage predicted, in its maps), the optimised hands
and the lift test (``bigrasp.grasp.study.grasp_trial``)."""
from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from bigrasp.datasets import load_dataset
from bigrasp.datasets.store import records_fingerprint
from bigrasp.errors import InputError
from bigrasp.grasp.study import GraspStudyConfig, base_method, grasp_trial, targets_for
from bigrasp.records import ObjectRecord


def trial_inputs(root: str | Path, object_id: str, method: str, maps_dir: str | Path) -> str:
    """A 16-hex-digit hash of what ``dataset_trial`` reads: the object's record and mesh and, for
    our method, its predicted contacts in ``maps_dir``. A trial keyed on it (not on the whole
    dataset or the maps' folder) stays cached when other objects join the dataset or the split's
    evaluation is redone with the same result."""
    h = hashlib.sha256(records_fingerprint(root, [object_id]).encode())
    paths = [Path(ObjectRecord.load(Path(root) / f"{object_id}.npz").mesh_path)]
    if base_method(method) == "ours":
        paths.append(Path(maps_dir) / f"{object_id}.npz")
    for path in paths:
        if not path.is_file():
            raise InputError(path, f"missing: the grasp trial of {object_id} ({method}) reads it")
        h.update(path.name.encode() + b"\n" + path.read_bytes())
    return h.hexdigest()[:16]


def dataset_trial(work: str | Path, root: str | Path, object_id: str, method: str, maps_dir: str | Path,
                  cfg: GraspStudyConfig) -> dict:
    """The trial row of ``object_id`` under ``method``, its files written into ``work``; only our
    own method's grasps are drawn (``grasp.png``, ``sim.png``: the ones the report shows)."""
    rec = load_dataset(root).record(object_id)
    contacts = None
    if base_method(method) == "ours":
        with np.load(Path(maps_dir) / f"{object_id}.npz") as z:
            contacts = {"left": rec.points[z["left_idx"]], "right": rec.points[z["right_idx"]]}
    left, right = targets_for(method, rec, contacts, np.random.default_rng(cfg.seed), cfg)
    shown = method == "ours"          # the report shows only our grasps: render no others
    row = grasp_trial(rec, method, left, right, cfg, work_dir=work, picture=shown)
    if shown:
        row["picture"] = str(Path(work) / "grasp.png")           # the posed hands on the object, two views
        row["sim_picture"] = str(Path(work) / "sim.png")
    return row
