"""`bigrasp predict`: its overrides, and each file printed as its mesh finishes (after a lift test, its outcome)."""
import json
from pathlib import Path

from bigrasp.flows import cli


def test_a_written_sim_json_is_followed_by_the_lift_outcome(tmp_path, capsys):
    sim = tmp_path / "ycb_025_mug" / "sim.json"
    sim.parent.mkdir()
    sim.write_text(json.dumps({"success": False, "trial": {
        "success": False, "lift_height": 0.1402, "tilt_deg": 15.23, "dropped": False,
        "verify_tried": 3, "verify_passed": True}}))
    cli._print_written(str(tmp_path / "ycb_025_mug" / "contacts.json"))
    cli._print_written(str(sim))
    assert capsys.readouterr().out.splitlines() == [
        f"wrote {tmp_path / 'ycb_025_mug' / 'contacts.json'}",
        f"wrote {sim}",
        "  ycb_025_mug: failed: rose 14.0 cm, tilt 15.2°; check passed in 3 pairing(s)"]


def test_outcome_without_simulation_or_check():
    from bigrasp.grasp.outcome import outcome_text

    assert outcome_text({"opt_s": 1.0}) == "optimised"
    assert outcome_text({"success": True, "lift_height": 0.15, "tilt_deg": 2.04, "dropped": False,
                         "verify_tried": 0}) == "lifted: rose 15.0 cm, tilt 2.0°"
    assert outcome_text({"success": False, "lift_height": 0.001, "tilt_deg": 40.0, "dropped": True,
                         "verify_tried": 16, "verify_passed": False}) == \
        "failed: rose 0.1 cm, tilt 40.0°, dropped; check found none in 16 pairing(s)"


def test_units_and_up_flags_override_only_when_given():
    parse = cli._parser().parse_args
    args = parse(["predict", "m.obj", "--out", "o", "--set", "data.units=mm", "--set", "data.up=y"])
    assert cli.predict_overrides(args) == ["data.units=mm", "data.up=y"]         # --set is kept
    args = parse(["predict", "m.obj", "--out", "o", "--units", "m", "--check"])
    assert cli.predict_overrides(args) == ["data.units=m", "grasp.check=true"]


def test_an_unexpected_failure_on_one_mesh_is_one_error_and_the_others_complete(tmp_path, monkeypatch):
    import bigrasp.predict as P

    def fake_predict_mesh(path, models, out_root, opts):
        if "bad" in str(path):
            raise TypeError("unsupported operand")
        out = tmp_path / "out" / path.stem if hasattr(path, "stem") else tmp_path / "out" / str(path)
        return out, {}

    class Models:
        def to(self, device):
            return self

    monkeypatch.setattr(P, "predict_mesh", fake_predict_mesh)
    written, errors = P.predict_many(["a_bad.obj", "good.obj"], Models(), tmp_path / "out", P.PredictOptions())
    assert written == [str(tmp_path / "out" / "good.obj" / "contacts.json")]
    assert errors == [{"id": "a_bad", "source": "a_bad.obj", "reason": "failed: TypeError: unsupported operand"}]


def test_trial_files_are_strict_json():
    import math
    import numpy as np
    from bigrasp.grasp.study import strict_json

    row = {"agreement": float("nan"), "q1": np.float32(0.25), "n": np.int64(3), "ok": np.bool_(True),
           "pts": np.array([[1.0, np.inf]]), "nested": [{"x": -math.inf}]}
    assert json.loads(json.dumps(strict_json(row), allow_nan=False)) == {
        "agreement": None, "q1": 0.25, "n": 3, "ok": True, "pts": [[1.0, None]], "nested": [{"x": None}]}


def test_two_inputs_with_one_stem_do_not_overwrite_each_other(tmp_path, monkeypatch):
    import bigrasp.predict as P

    class Models:
        def to(self, device):
            return self

    monkeypatch.setattr(P, "predict_mesh", lambda path, models, out_root, opts: (tmp_path / Path(path).stem, {}))
    written, errors = P.predict_many(["a/mug.obj", "b/mug.ply", "c/pot.obj"], Models(), tmp_path, P.PredictOptions())
    assert written == [str(tmp_path / "mug" / "contacts.json"), str(tmp_path / "pot" / "contacts.json")]
    assert len(errors) == 1 and errors[0]["source"] == "b/mug.ply" and "a/mug.obj" in errors[0]["reason"]


class _SplitStep:
    """A grasp step in two parts, as ``bigrasp.grasp.predict_grasp.PredictGrasp``: ``prepare`` here,
    ``run`` in a worker (module level, so that it pickles)."""

    def prepare(self, path, out, ctx):
        import os
        return {"stem": Path(path).stem, "out": str(out), "here": os.getpid()}

    def run(self, job):
        import os

        import torch

        from bigrasp.errors import InputError
        if job["stem"] == "broken":
            raise InputError(f"{job['stem']}.obj", "the lift test needs a closed mesh")
        f = Path(job["out"]) / "grasp.json"
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(json.dumps({"pid": os.getpid(), "threads": torch.get_num_threads(), "here": job["here"]}))
        return [str(f)]


def test_with_workers_the_grasps_run_in_worker_processes_and_come_out_in_input_order(tmp_path, monkeypatch):
    """``predict_many(workers=2)`` with a step that splits: the contacts here, the grasps in spawned
    processes on one torch thread; the files and errors in input order, a worker's input error is
    that mesh's error line and the others complete, each mesh's files reported once."""
    import os

    import bigrasp.predict as P

    class Models:
        def to(self, device):
            return self

    monkeypatch.setattr(P, "predict_mesh", lambda path, models, out_root, opts: (tmp_path / Path(path).stem, {}))
    reported = []
    names = ["mug.obj", "broken.obj", "pan.obj", "pot.obj"]
    written, errors = P.predict_many(names, Models(), tmp_path, P.PredictOptions(), after=_SplitStep(),
                                     on_written=reported.append, workers=2)
    assert written == [str(tmp_path / s / f) for s in ("mug", "pan", "pot") for f in ("contacts.json", "grasp.json")]
    assert sorted(reported) == sorted(written)
    assert errors == [{"id": "broken", "source": "broken.obj", "reason": "the lift test needs a closed mesh"}]
    for s in ("mug", "pan", "pot"):
        info = json.loads((tmp_path / s / "grasp.json").read_text())
        assert info["here"] == os.getpid() != info["pid"] and info["threads"] == 1


def test_one_mesh_or_one_worker_runs_the_step_whole_here(tmp_path, monkeypatch):
    import os

    import bigrasp.predict as P

    class Models:
        def to(self, device):
            return self

    monkeypatch.setattr(P, "predict_mesh", lambda path, models, out_root, opts: (tmp_path / Path(path).stem, {}))

    class Whole(_SplitStep):
        def __call__(self, path, out, ctx):
            return self.run(self.prepare(path, out, ctx))

    for names, workers in ((["mug.obj"], 2), (["mug.obj", "pan.obj"], 1)):
        P.predict_many(names, Models(), tmp_path, P.PredictOptions(), after=Whole(), workers=workers)
        assert json.loads((tmp_path / "mug" / "grasp.json").read_text())["pid"] == os.getpid()
