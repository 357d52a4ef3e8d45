"""contacts.json tells the balance of the contacts it gives: ``refinement_reached`` and
``balanced`` are true only when the two output centres are within w_r of the gravity line, and the
pair's own balance is a separate field."""
import json

import numpy as np
import pytest

from bigrasp.objects.families import generate_object
from bigrasp.physics import balance_distance
from bigrasp.predict import PredictOptions, predict_mesh

from .test_model_set import _set


@pytest.fixture(scope="module")
def mug_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("mesh") / "mug.obj"
    generate_object("mug", 3).mesh.export(path)
    return path


@pytest.mark.parametrize("w_r", [0.0, 10.0])
def test_refinement_reached_means_the_output_contacts_are_balanced(mug_path, tmp_path, w_r):
    ms = _set(0)
    ms.config.refine.w_r, ms.config.refine.max_iters = w_r, 5
    out, ctx = predict_mesh(mug_path, ms, tmp_path, PredictOptions(n_points=1500, picture=False))
    js = json.loads((out / "contacts.json").read_text())
    pred, frame = ctx["prediction"], ctx["frame"]
    centres = [frame.to_normalised(np.asarray(js[h]["center"])) for h in ("left", "right")]
    assert js["balance_distance"] == pytest.approx(float(balance_distance(*centres)), abs=1e-5)
    assert js["balanced"] is js["refinement_reached"] is (js["balance_distance"] < w_r)
    assert js["balance_threshold"] == w_r and js["contact_method"] == "patch"
    assert js["balance_distance_pair"] == pytest.approx(pred.pair_balance, abs=1e-5)
    for hand in ("left", "right"):
        assert js[hand]["hand_sized"] and js[hand]["reach"] >= 0.015   # metres: the mesh is in metres
        assert js[hand]["n_points"] == len(js[hand]["points"])
