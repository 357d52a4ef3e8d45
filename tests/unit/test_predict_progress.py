"""`bigrasp predict` prints each file as its mesh finishes, and after a lift test its outcome."""
import json

from bigrasp import cli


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
