"""The stage caches' keys under Prefect: an argument an ``artifact_task`` leaves unkeyed does not
re-run it, and objects added to the validation split leave the training key alone."""
from __future__ import annotations

from prefect import flow

from bigrasp.tasks.caching import artifact_task

CALLS: list[str] = []


@artifact_task("unkeyed-demo", unkeyed=("where",))
def _demo(work: str, stamp: str, where: str) -> dict:
    CALLS.append(where)
    return {"stamp": stamp, "where": where}


@flow
def _twice(cache: str, calls: list[tuple[str, str]]) -> list[dict]:
    return [_demo(cache, stamp=s, where=w) for s, w in calls]


def test_an_unkeyed_argument_does_not_rerun_the_task(prefect_harness, tmp_path):
    CALLS.clear()
    rows = _twice(str(tmp_path), [("s1", "eval-a"), ("s1", "eval-b"), ("s2", "eval-b")])
    assert CALLS == ["eval-a", "eval-b"]                      # eval-b with s1: the cached result
    assert [r["where"] for r in rows] == ["eval-a", "eval-a", "eval-b"]
    assert len(list((tmp_path / "unkeyed-demo").iterdir())) == 2


def test_validation_objects_leave_the_training_key_alone(prefect_harness, isolated_home):
    """The same dataset built again with a validation object more: the training objects' records
    are rewritten byte for byte, so the key the training stages read is the same."""
    from bigrasp.experiments.core import dataset_identity
    from bigrasp.flows.cli import _compose
    from bigrasp.flows.prepare import build_dataset

    base = ["data.categories=[mug]", "data.objects_per_category=2", "data.train_per_category=1",
            "data.n_points=256", "data.workers=1", "crowd.n_workers=8", "data.name=toy_val"]
    first = build_dataset(_compose([*base, "data.val_per_category=0"])[0])
    train = [s["id"] for s in first["specs"] if s["split"] == "train"]
    before = dataset_identity(first["root"], train)
    second = build_dataset(_compose([*base, "data.val_per_category=1"])[0])
    assert sorted(s["split"] for s in second["specs"]) == ["test", "train", "val"]
    assert [s["id"] for s in second["specs"] if s["split"] == "train"] == train
    assert second["stamp"] != first["stamp"]                   # the dataset as a whole did change
    assert dataset_identity(second["root"], train) == before
