"""A dataset stage's worker that dies (killed for memory, a native crash) costs only its object."""
import os

from bigrasp.datasets.build import run_stage
from bigrasp.datasets.plan import ObjectSpec


def _work(spec, factor):
    if spec.id == "bad":
        os._exit(1)                    # as the kernel's OOM killer would end it
    return spec.seed * factor


def test_a_dead_worker_is_one_error_and_every_other_object_completes():
    specs = [ObjectSpec(id=i, category="mug", split="test", seed=k, source=f"/m/{i}.obj")
             for k, i in enumerate(["a", "bad", "c", "d", "e"])]
    results, errors = run_stage("mesh", _work, specs, (10,), workers=2)
    assert results == {"a": 0, "c": 20, "d": 30, "e": 40}
    assert len(errors) == 1 and errors[0]["id"] == "bad" and errors[0]["source"] == "/m/bad.obj"
    assert "worker process died" in errors[0]["reason"]
